"""Cell-list neighbour search.

Particles are binned into square (cubic) cells of side = the list radius on a
grid anchored at the origin (cell c_a = floor(x_a / cutoff), the same for a
particle on every rank), sorted by (cell, global id), and their positions
copied in that order so each cell is one contiguous block of memory. The
candidates of each owned particle are gathered from its 3^d surrounding
cells, visited in a fixed order, each cell's particles in global-id order.
That order depends only on the particles within the cutoff, never on the rank
count or the local array layout, so every neighbour sum is taken in the same
order on any decomposition: 1-rank and 2-rank runs are identical up to the
pressure solve.

The cells of one row along x are adjacent in the sorted arrays, so a
particle's candidates are 3^(d-1) contiguous runs. One pass writes the list
(and, on request, the sub-list within a smaller radius for the short-range
operators), into a buffer sized from the local density.

Memory: O(n) for the cell keys and the sorted copy, O(cells in the bounding
box of the local particles) for the cell table, and the CSR list itself,
O(n * neighbours): linear in everything.
"""
import numba as nb
import numpy as np

from .operators import coordinates, offset_from

IDX = np.int32        # dtype of the neighbour indices (local indices < 2^31; half the memory traffic of int64)


@nb.njit(cache=True)
def _cell_keys(pos, gid, inv_cell):
    """(keys, ncell, sort_keys): each particle's cell floor(x_a / cell) as a
    row-major index over the bounding box of the cells (x fastest), the cells
    per axis, and the unique (cell, gid) key key * (max gid + 1) + gid. One
    pass for what took two kernels, two axis reductions and two temporaries."""
    n, d = pos.shape
    cc = np.empty((n, d), np.int64)
    cmin = np.zeros(d, np.int64)
    cmax = np.zeros(d, np.int64)
    gmax = 0
    for i in range(n):
        for a in range(d):
            c = int(np.floor(pos[i, a] * inv_cell))
            cc[i, a] = c
            if i == 0 or c < cmin[a]:
                cmin[a] = c
            if i == 0 or c > cmax[a]:
                cmax[a] = c
        if i == 0 or gid[i] > gmax:
            gmax = gid[i]
    ncell = cmax - cmin + 1
    keys = np.empty(n, np.int64)
    sort_keys = np.empty(n, np.int64)
    for i in range(n):
        k = 0
        for a in range(d - 1, -1, -1):
            k = k * ncell[a] + (cc[i, a] - cmin[a])
        keys[i] = k
        sort_keys[i] = k * (gmax + 1) + gid[i]
    return keys, ncell, sort_keys


@nb.njit(cache=True, inline="always")
def _scan_d(pos, keys, spos, order, n_own, ncell, cell_start, cutoff2, inner2, ptr, idx, ptr_in, idx_in,
            mid2, ptr_mid, idx_mid, span, start, half, d):
    cap, cap_in, cap_mid = len(idx), len(idx_in), len(idx_mid)
    cc = np.empty(d, np.int64)
    off = np.zeros(d, np.int64)
    nnz = ptr[start]
    nnz_in = ptr_in[start]
    nnz_mid = ptr_mid[start]
    for i in range(start, n_own):
        k = keys[i]
        for a in range(d):
            cc[a] = k % ncell[a]
            k //= ncell[a]
        xi, yi, zi = coordinates(pos, i, d)
        for a in range(1, d):
            off[a] = -span
        while True:
            # the cells (x-span .. x+span) of one row are contiguous in the sorted arrays
            inside = True
            kk = 0
            for a in range(d - 1, 0, -1):
                c = cc[a] + off[a]
                if c < 0 or c >= ncell[a]:
                    inside = False
                    break
                kk = kk * ncell[a] + c
            if inside:
                kk = kk * ncell[0] + cc[0]
                lo = cell_start[kk - min(span, cc[0])]
                hi = cell_start[kk + 1 + min(span, ncell[0] - 1 - cc[0])]
                if half:
                    lo = max(lo, i + 1)      # the sorted index is the local one (``_search``)
                for t in range(lo, hi):
                    r2 = offset_from(spos, t, xi, yi, zi, d)[3]
                    if r2 >= cutoff2:
                        continue
                    j = order[t]
                    if j != i:
                        if nnz == cap:
                            return i, 0
                        idx[nnz] = j
                        nnz += 1
                        if r2 < mid2:
                            if nnz_mid == cap_mid:
                                return i, 2
                            idx_mid[nnz_mid] = j
                            nnz_mid += 1
                        if r2 < inner2:
                            if nnz_in == cap_in:
                                return i, 1
                            idx_in[nnz_in] = j
                            nnz_in += 1
            a = 1
            while a < d:
                off[a] += 1
                if off[a] <= span:
                    break
                off[a] = -span
                a += 1
            if a >= d:
                break
        ptr[i + 1] = nnz
        ptr_in[i + 1] = nnz_in
        ptr_mid[i + 1] = nnz_mid
    return n_own, -1


@nb.njit(cache=True)
def _scan(pos, keys, spos, order, n_own, ncell, cell_start, cutoff2, inner2, ptr, idx, ptr_in, idx_in,
          mid2, ptr_mid, idx_mid, span=1, start=0, half=False):
    """One pass over the owned particles (in local order) writing the
    candidates within the cutoff to ``idx``, those within the inner radius
    to ``idx_in`` and those within a second one to ``idx_mid`` (a squared
    radius < 0: no such sub-list). The candidates are the particles of the
    (2 span + 1)^d cells about each one's own (span 1: cells of side >= the
    cutoff; 2: of half of it). Rows ``start`` on (the rows before and
    ``ptr*[:start + 1]`` as a call that stopped there left them); returns the
    row at which a buffer ran full and which (0 ``idx``, 1 ``idx_in``, 2
    ``idx_mid``; that row's entries not written: the caller grows the buffer
    and calls again from that row), or ``(n_own, -1)`` when done. With
    ``half`` (the particles in the sorted order, every one owned) only the
    candidates after each particle in that order: the upper half of a
    symmetric list (``_from_upper_half``). Why
    not count on and scan again: a second scan cost as much as the first (the
    height fit's list in 3D, whose points are a shell, holds twice the ball's
    share of its candidates, so its estimate was short every step). (The
    body takes the dimension as a literal: compile-time branches, as in
    kernels/operators.py.)"""
    d = spos.shape[1]
    if d == 2:
        return _scan_d(pos, keys, spos, order, n_own, ncell, cell_start, cutoff2, inner2, ptr, idx, ptr_in, idx_in,
                       mid2, ptr_mid, idx_mid, span, start, half, 2)
    if d == 3:
        return _scan_d(pos, keys, spos, order, n_own, ncell, cell_start, cutoff2, inner2, ptr, idx, ptr_in, idx_in,
                       mid2, ptr_mid, idx_mid, span, start, half, 3)
    return _scan_d(pos, keys, spos, order, n_own, ncell, cell_start, cutoff2, inner2, ptr, idx, ptr_in, idx_in,
                   mid2, ptr_mid, idx_mid, span, start, half, d)


@nb.njit(cache=True)
def _candidates(keys, n_own, ncell, cell_start, span=1):
    """Total number of candidates (particles in the (2 span + 1)^d cells) of the owned particles."""
    d = len(ncell)
    total = 0
    for i in range(n_own):
        k = keys[i]
        c0 = k % ncell[0]
        rest = k // ncell[0]
        lo_x = max(c0 - span, 0)
        hi_x = min(c0 + span, ncell[0] - 1)
        if d == 1:
            total += cell_start[rest * ncell[0] + hi_x + 1] - cell_start[rest * ncell[0] + lo_x]
            continue
        c1 = rest % ncell[1]
        c2 = rest // ncell[1]
        for o2 in range(-span, span + 1) if d == 3 else range(0, 1):
            z = c2 + o2
            if z < 0 or (d == 3 and z >= ncell[2]):
                continue
            for o1 in range(-span, span + 1):
                y = c1 + o1
                if y < 0 or y >= ncell[1]:
                    continue
                row = (z * ncell[1] + y) * ncell[0]
                total += cell_start[row + hi_x + 1] - cell_start[row + lo_x]
    return total


@nb.njit(cache=True)
def _cell_table(skey, n_cells):
    start = np.zeros(n_cells + 1, np.int64)
    for s in range(len(skey)):
        start[skey[s] + 1] += 1
    for k in range(n_cells):
        start[k + 1] += start[k]
    return start


# expected fill of the candidate cells: the ball's share of the 3^d cells of side = radius
# (of the (2 span + 1)^d cells of side radius / span, the same share)
_BALL_SHARE = {1: 2 / 3, 2: np.pi / 9, 3: 4 * np.pi / 81}


def cell_order(pos, gid, cell):
    """(keys, ncell, order): the cell of every particle on the grid of side
    ``cell`` (m) anchored at the origin (row-major index over the particles'
    bounding box of cells, x fastest; ``ncell`` cells per axis) and the
    permutation that sorts the particles by (cell, global id).

    The order depends on the positions and ids only, not on the input order or
    the bounding box. The stepper keeps each rank's particles in this order
    (``Simulation.step``), so neighbours are near each other in memory and a
    particle's neighbour list is nearly sorted by local index; the argsort is
    stable (timsort), cheap on input that is already nearly in this order.
    """
    keys, ncell, sort_keys = _cell_keys(pos, gid, 1.0 / cell)
    # (cell, gid) order as one int64 key (unique, so any sort algorithm gives the same order)
    order = np.argsort(sort_keys, kind="stable")
    return keys, ncell, order


def build_neighbour_list(pos, gid, n_own, cutoff, inner=None, fill=None, cells=None, order_cell=None):
    """Candidates within ``cutoff`` (m) of each owned particle (distance at
    the given positions, strictly less than ``cutoff``).

    ``fill``: (entries per owned particle of the list, then of each sub-list)
    of a previous call on a similar set (the stepper's last step), which sizes
    the buffers when it asks for more than the density estimate: in 3D that
    estimate is 16-25 % short on the dam break (wall and dummy layers), and a
    short buffer is grown (copied) during the scan.

    ``cells``: ``cell_order(pos, gid, cutoff)`` of these very particles when
    the caller has it and they are already in that order (the stepper's
    particles on a rank without halo, sorted this step): the sort is then
    not done twice.

    Returns ``(ptr, idx)``: CSR arrays, ``ptr`` of length ``n_own + 1``; the
    candidates of particle i are ``idx[ptr[i]:ptr[i+1]]`` (local indices) in
    the rank-independent order described in the module docstring. With
    ``inner`` (m, < cutoff) returns ``(ptr, idx, ptr_in, idx_in)``, the second
    pair the sub-list strictly within ``inner``, in the same order; with
    ``inner = (r1, r2)`` one such pair per radius (at most two).

    ``order_cell`` (m, >= ``cutoff``; default ``cutoff``): the lists come in
    the (cell, gid) order of the grid of this side (``cells``, when given, is
    then of that grid), the order of the list at radius ``order_cell``. Why: a
    list shorter than the stepper's longest radius (the main list once the
    height fit has its own, ``build_surface_list``) keeps the order of the
    long one, so every neighbour sum is the same to the bit. Up to
    order_cell = 2 cutoff the search runs on the long grid's cells (its
    distance tests are the long list's, its writes the short one's); beyond,
    on cells of half the cutoff, the rows then put in that order by one
    transpose of the symmetric list on one rank (``_symmetric_rows_in_order``)
    or one counting sort over all entries with halo rows (``_rows_in_order``).
    Measured on the 3D drop (docs/journal/3d.md, session s22-d3b): at
    order_cell / cutoff = 2.5 (R/l0 = 20) the sort's way takes half the time
    of the long cells', at 1.56 (R/l0 = 10) the long cells' way is the faster;
    with the transpose and the half cells (session s23-perf3) the two ways
    take the same time at 1.56 (31 ms a step, 1 rank, loaded host), and at
    2.5 the sort's way 183 ms against 370 with the counting sort.
    """
    radii = () if inner is None else tuple(inner) if np.ndim(inner) else (inner,)
    if len(radii) > 2:
        raise ValueError(f"at most two sub-list radii, got {len(radii)}")
    if order_cell is not None and order_cell > 2.0 * cutoff:
        return _in_order_of(pos, gid, n_own, cutoff, radii, fill, cells, order_cell)
    cell = cutoff if order_cell is None else max(order_cell, cutoff)
    return _search(pos, gid, n_own, cutoff, radii, fill, cells, cell, 1)


def _search(pos, gid, n_own, cutoff, radii, fill, cells, cell, span):
    """``build_neighbour_list``'s lists within ``cutoff`` and ``radii`` (m), searched on the
    grid of side ``cell`` (>= cutoff / span) over the (2 span + 1)^d cells about each
    particle's, each row in that grid's (cell, gid) order (``cells``: as there)."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    d = pos.shape[1]
    n = len(pos)
    if n == 0 or n_own == 0:
        z = (np.zeros(n_own + 1, np.int64), np.zeros(0, IDX))
        return z * (1 + len(radii))
    if cells is None:
        keys, ncell, order = cell_order(pos, gid, cell)
        order = order.astype(IDX)
        skeys = keys[order]
        spos = pos[order]
    else:
        keys, ncell, _ = cells
        order = np.arange(n, dtype=IDX)
        skeys = keys
        spos = pos
    cell_start = _cell_table(skeys, int(np.prod(ncell)))
    # capacity: the ball's share of the candidates, with a margin (the scan grows a short buffer)
    expect = _BALL_SHARE[d] * _candidates(keys, n_own, ncell, cell_start, span) * (3 * cutoff / ((2 * span + 1) * cell)) ** d
    caps = [int(1.15 * expect) + 64] + [int(1.15 * expect * (r / cutoff) ** d) + 64 for r in radii]
    if fill is not None:
        caps = [max(c, int(1.03 * f * n_own) + 64) for c, f in zip(caps, fill)] + caps[len(fill):]
    caps, r2 = _three_lists(caps, radii)
    # one rank, the particles already sorted (the stepper's) and the cells a longer list's: the
    # list is symmetric and its rows' order ascending local index, so each pair is tested once
    # (half the distance tests) and the lower halves are the upper halves' transpose. Only on
    # the longer cells, where most candidates fail the test (the 3D drop at R/l0 = 10, cells
    # 1.56 cutoff, nearly all pairs: the neighbour stage 5.3-5.6 -> 3.8-4.2 of the solve); on
    # cells of the cutoff the transpose costs more than the tests it saves (2D drops: 0.70 ->
    # 0.76 of the solve at 1e3 particles, 0.34 -> 0.46 at 5e3; session s23-perf3)
    half = cells is not None and n_own == n and span == 1 and cell > cutoff
    if half:
        caps = [c // 2 + 64 for c in caps]
    lists = _written(lambda ptrs, bufs, start: _scan(pos, keys, spos, order, n_own, ncell, cell_start, cutoff * cutoff,
                                                     r2[0], ptrs[0], bufs[0], ptrs[1], bufs[1], r2[1], ptrs[2],
                                                     bufs[2], span, start, half), n_own, caps, 1 + len(radii))
    if not half:
        return lists
    out = ()
    for k in range(0, len(lists), 2):
        out += _from_upper_half(lists[k], lists[k + 1])
    return out


@nb.njit(cache=True)
def _from_upper_half(ptr_u, idx_u):
    """(ptr, idx): the symmetric list whose row i holds, in ascending order, the j < i that have
    i in their upper row and then i's own upper row (the j > i, ascending): each row the
    entries of the full search in its order (ascending index). One pass writes both halves:
    the rows j in ascending order, each copying its upper row and dealing j to the lower
    part of the rows it lists."""
    n = len(ptr_u) - 1
    count = np.zeros(n + 1, np.int64)
    for i in range(n):
        count[i + 1] += ptr_u[i + 1] - ptr_u[i]
    for e in range(len(idx_u)):
        count[idx_u[e] + 1] += 1
    for i in range(n):
        count[i + 1] += count[i]
    ptr = count
    out = np.empty(ptr[n], idx_u.dtype)
    low = ptr[:-1].copy()
    for j in range(n):
        base = ptr[j + 1] - (ptr_u[j + 1] - ptr_u[j])
        for e in range(ptr_u[j], ptr_u[j + 1]):
            i = idx_u[e]
            out[base + e - ptr_u[j]] = i
            out[low[i]] = j
            low[i] += 1
    return ptr, out


def _three_lists(caps, radii):
    """The scan's and the filter's three buffers (the list and two sub-lists): ``caps`` padded
    with empty buffers, and the sub-lists' squared radii (m^2) padded with -1 (no entry is
    below it), for the ``len(radii)`` (<= 2) sub-lists asked for."""
    return caps + [0] * (3 - len(caps)), [r * r for r in radii] + [-1.0] * (2 - len(radii))


def _written(kernel, n_own, caps, n_lists):
    """The lists a resumable kernel (``_scan``, ``_filter``: ``kernel(ptrs, bufs, start)`` ->
    (row, which)) writes into buffers of capacities ``caps``: a buffer that runs full at a row
    grows to its fill so far extrapolated over all the rows, with a margin (at least doubled),
    and the kernel goes on from that row. Returns ``(ptr, idx)`` of the first ``n_lists``."""
    ptrs = [np.zeros(n_own + 1, np.int64) for _ in range(3)]
    bufs = [np.empty(c, IDX) for c in caps]
    start = 0
    while True:
        start, k = kernel(ptrs, bufs, start)
        if k < 0:
            break
        used = ptrs[k][start]
        grown = np.empty(max(2 * len(bufs[k]) + 64, int(1.15 * used * n_own / max(start, 1)) + 64), IDX)
        grown[:used] = bufs[k][:used]
        bufs[k] = grown
    # views: the unused margin (<= 15 % of the list, typically) is cheaper than a copy
    out = []
    for k in range(n_lists):
        out += [ptrs[k], bufs[k][:ptrs[k][n_own]]]
    return tuple(out)


@nb.njit(cache=True, inline="always")
def _filter_d(ptr, idx, pos, n_own, cutoff2, inner2, ptr_o, idx_o, ptr_in, idx_in, mid2, ptr_mid, idx_mid, start,
              d):
    cap, cap_in, cap_mid = len(idx_o), len(idx_in), len(idx_mid)
    nnz = ptr_o[start]
    nnz_in = ptr_in[start]
    nnz_mid = ptr_mid[start]
    for i in range(start, n_own):
        xi, yi, zi = coordinates(pos, i, d)
        for e in range(ptr[i], ptr[i + 1]):
            j = idx[e]
            # the scan's own operations (offset_from), so the same entries as a search at ``pos``
            r2 = offset_from(pos, j, xi, yi, zi, d)[3]
            if r2 >= cutoff2:
                continue
            # the appends are written out as in _scan_d: one shared inline helper returning the three
            # fills and a code doubled the 3D drop's neighbour stage (27 -> 52 ms at R/l0 = 10, session 23)
            if nnz == cap:
                return i, 0
            idx_o[nnz] = j
            nnz += 1
            if r2 < mid2:
                if nnz_mid == cap_mid:
                    return i, 2
                idx_mid[nnz_mid] = j
                nnz_mid += 1
            if r2 < inner2:
                if nnz_in == cap_in:
                    return i, 1
                idx_in[nnz_in] = j
                nnz_in += 1
        ptr_o[i + 1] = nnz
        ptr_in[i + 1] = nnz_in
        ptr_mid[i + 1] = nnz_mid
    return n_own, -1


@nb.njit(cache=True)
def _filter(ptr, idx, pos, n_own, cutoff2, inner2, ptr_o, idx_o, ptr_in, idx_in, mid2, ptr_mid, idx_mid, start):
    """``_scan``'s writes over the entries of the list (ptr, idx) instead of the cells'
    candidates (resumable as ``_scan``)."""
    d = pos.shape[1]
    if d == 2:
        return _filter_d(ptr, idx, pos, n_own, cutoff2, inner2, ptr_o, idx_o, ptr_in, idx_in, mid2, ptr_mid,
                         idx_mid, start, 2)
    if d == 3:
        return _filter_d(ptr, idx, pos, n_own, cutoff2, inner2, ptr_o, idx_o, ptr_in, idx_in, mid2, ptr_mid,
                         idx_mid, start, 3)
    return _filter_d(ptr, idx, pos, n_own, cutoff2, inner2, ptr_o, idx_o, ptr_in, idx_in, mid2, ptr_mid, idx_mid,
                     start, d)


def filtered_list(ptr, idx, pos, n_own, cutoff, inner=None, fill=None):
    """``build_neighbour_list(pos, ..., cutoff, inner)``'s lists taken from a longer list (ptr,
    idx) that holds every pair within ``cutoff`` at ``pos`` (a list kept over steps, built at
    a radius longer by twice the largest move since: ``[kernel] keep_skin``): its entries
    within ``cutoff`` (and each of ``inner``) at ``pos``, tested as the search tests them, in
    the longer list's order. One pass over its entries (about (1 + keep/r)^d of the lists')
    instead of the search's candidates, sort and cell table; every row holds exactly the
    entries the search would give, so every kernel reads what it reads on a list of this
    step (their order, that of the longer list's build, differs: round-off)."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    radii = () if inner is None else tuple(inner) if np.ndim(inner) else (inner,)
    if len(radii) > 2:
        raise ValueError(f"at most two sub-list radii, got {len(radii)}")
    d = pos.shape[1]
    caps = [len(idx) + 64] + [int(1.15 * len(idx) * (r / cutoff) ** d) + 64 for r in radii]
    if fill is not None:
        caps = [caps[0]] + [max(c, int(1.03 * f * n_own) + 64) for c, f in zip(caps[1:], fill[1:])]
    caps, r2 = _three_lists(caps, radii)
    return _written(lambda ptrs, bufs, start: _filter(ptr, idx, pos, n_own, cutoff * cutoff, r2[0], ptrs[0],
                                                      bufs[0], ptrs[1], bufs[1], r2[1], ptrs[2], bufs[2], start),
                    n_own, caps, 1 + len(radii))


@nb.njit(cache=True)
def _rows_in_order(ptr, idx, rank, order):
    """Each row of the CSR list ``idx`` put in ascending ``rank`` of its entries (in place;
    ``order`` the inverse permutation of ``rank``): the entries are bucketed by rank (one
    counting sort over all of them), then dealt to their rows in ascending rank, so each
    row comes out sorted. O(entries + particles), no per-row sort."""
    n = len(rank)
    count = np.zeros(n + 1, np.int64)
    for e in range(len(idx)):
        count[rank[idx[e]] + 1] += 1
    for v in range(n):
        count[v + 1] += count[v]
    row_of = np.empty(len(idx), np.int32)
    for i in range(len(ptr) - 1):
        for e in range(ptr[i], ptr[i + 1]):
            v = rank[idx[e]]
            row_of[count[v]] = i
            count[v] += 1
    cursor = ptr[:-1].copy()
    start = 0
    for v in range(n):           # count[v] is now the end of rank v's bucket
        j = order[v]
        for s in range(start, count[v]):
            i = row_of[s]
            idx[cursor[i]] = j
            cursor[i] += 1
        start = count[v]


@nb.njit(cache=True)
def _symmetric_rows_in_order(ptr, idx, order):
    """The rows of a symmetric CSR list (every particle has a row, and j is in
    row i exactly when i is in row j) with each row's entries in ascending rank
    (``order``: the particles in ascending rank): the rows j are walked in
    ascending rank and j dealt to the rows of its own entries, so each row
    receives its entries in ascending rank. One pass of the counting sort's two
    (``_rows_in_order``, whose first pass is this transpose and, on a symmetric
    list, returns the list itself). Returns the new index array."""
    out = np.empty_like(idx)
    cursor = ptr[:-1].copy()
    for v in range(len(order)):
        j = order[v]
        for e in range(ptr[j], ptr[j + 1]):
            i = idx[e]
            out[cursor[i]] = j
            cursor[i] += 1
    return out


def _in_order_of(pos, gid, n_own, cutoff, radii, fill, cells, order_cell):
    """``build_neighbour_list`` searched on cells of side ``cutoff``, its rows
    in the (cell, gid) order of the grid of side ``order_cell``.

    Without halo copies (every particle owned: one rank) the list is symmetric,
    its distance tests being (r_j - r_i)^2 = (r_i - r_j)^2 to the bit (a
    difference changes sign exactly), so its rows are put in order by one
    transpose (``_symmetric_rows_in_order``); with halo copies, whose rows are
    not listed, by the counting sort. As the rows are sorted afterwards, the
    search runs on cells of half the cutoff (the 5^d cells about a particle's
    hold 0.58 of the candidates of the 3^d cells of side cutoff in 3D, 0.69 in
    2D)."""
    n = len(pos)
    if n == 0 or n_own == 0:
        return _search(pos, gid, n_own, cutoff, radii, fill, None, cutoff, 1)
    if cells is not None:
        order = np.arange(n, dtype=np.int64)      # already in that order
    else:
        order = cell_order(np.ascontiguousarray(pos, dtype=np.float64), gid, order_cell)[2].astype(np.int64)
    lists = _search(pos, gid, n_own, cutoff, radii, fill, None, 0.5 * cutoff, 2)
    if n_own == n:
        return tuple(lists[k] if k % 2 == 0 else _symmetric_rows_in_order(lists[k - 1], lists[k], order)
                     for k in range(len(lists)))
    rank = np.empty(n, np.int64)
    rank[order] = np.arange(n, dtype=np.int64)
    for k in range(0, len(lists), 2):
        _rows_in_order(lists[k], lists[k + 1], rank, order)
    return lists


def build_surface_list(pos, gid, n_own, rows, points, cutoff, order_cell=None):
    """(ptr, idx): for each owned particle i with ``rows[i]`` the ``points``
    (local, > 0: a point) within ``cutoff`` (m), in the order of
    ``build_neighbour_list(..., order_cell=order_cell)``; other rows empty.

    The height fit's list (``StepState.surface_list``): its sums run over the
    flagged points only (a particle with no weight adds nothing), so a list
    over the flagged particles at the fit's reach gives the same sums, to the
    bit, as the full list at that reach, at a fraction of its entries (the
    3D drop at R/l0 = 20: 690 against 4779 per listed particle, and only the
    surface shell is listed; docs/journal/3d.md, session s22-d3b). The
    relative (cell, gid) order of a subset is that of the whole set: the
    grid is anchored at the origin and the cell key is monotone in
    (z, y, x) cell for any bounding box.
    """
    rows = np.asarray(rows[:n_own], dtype=np.bool_)
    mine = np.flatnonzero(rows)
    others = np.flatnonzero(np.asarray(points) > 0)
    others = others[(others >= n_own) | ~rows[np.minimum(others, n_own - 1)]] if n_own else others
    sub = np.concatenate([mine, others])
    p, i = build_neighbour_list(pos[sub], gid[sub], len(mine), cutoff, order_cell=order_cell)
    counts = np.zeros(n_own, np.int64)
    counts[mine] = np.diff(p)
    ptr = np.zeros(n_own + 1, np.int64)
    np.cumsum(counts, out=ptr[1:])
    return ptr, sub[i].astype(IDX)
