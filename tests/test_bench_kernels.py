"""The performance paths of issue 6 give the same results as the plain ones:
neighbour lists with a short capacity guess (clustered particles), the inner
sub-lists, the caller's cell sort, the PPE assembly when its first buffer guess is too small, the
row-selected pressure gradient, and the step's own (cell) ordering of the particles."""
import numpy as np
import pytest

from mpsmpi.kernels import DUMMY, FLUID
from mpsmpi.kernels.neighbours import build_neighbour_list
from mpsmpi.kernels.operators import gradient_scalar, gradient_scalar_rows
from mpsmpi.pressure_poisson import assemble_csr


def _brute(pos, i, radius):
    r = np.sqrt(((pos - pos[i]) ** 2).sum(axis=1))
    return set(np.nonzero((r < radius) & (np.arange(len(pos)) != i))[0])


def _clustered(rng, d=2):
    # a sparse background and a dense blob: the density guess of the list capacity is far too low
    return np.concatenate([rng.uniform(0, 1, (1500, d)), rng.uniform(0.5, 0.52, (600, d))])


def test_list_is_complete_when_the_capacity_guess_is_short():
    rng = np.random.default_rng(4)
    for d in (2, 3):
        pos = _clustered(rng, d)
        gid = rng.permutation(len(pos))
        ptr, idx, ptr_in, idx_in = build_neighbour_list(pos, gid, 1900, 0.06, inner=0.03)
        for i in range(0, 1900, 23):
            got = idx[ptr[i]:ptr[i + 1]]
            assert set(got) == _brute(pos, i, 0.06) and len(got) == len(set(got))
            # the inner list is the full list's entries within the inner radius, in the same order
            r = np.sqrt(((pos[got] - pos[i]) ** 2).sum(axis=1))
            assert np.array_equal(idx_in[ptr_in[i]:ptr_in[i + 1]], got[r < 0.03])


def test_list_sized_by_a_previous_fill_is_the_same_list_in_one_scan(monkeypatch):
    """``fill`` (entries per particle of an earlier list) sizes the buffers:
    the lists are those of the density guess and a right fill needs one scan;
    a fill that is too small, or the short density guess alone, still gives
    the whole list, each row completed once: a full buffer stops the scan at
    its row, grows, and the scan goes on from there (it used to scan twice)."""
    import mpsmpi.kernels.neighbours as nbmod

    rng = np.random.default_rng(6)
    for d in (2, 3):
        pos = _clustered(rng, d)
        gid = rng.permutation(len(pos))
        ref = build_neighbour_list(pos, gid, 1900, 0.06, inner=0.03)
        fill = (len(ref[1]) / 1900, len(ref[3]) / 1900)
        rows = []
        orig = nbmod._scan

        def counted(*a):
            stop, k = orig(*a)
            rows.append(stop - a[17])          # the rows this call completed (a[17]: its start)
            return stop, k

        monkeypatch.setattr(nbmod, "_scan", counted)
        for f, one_call in ((fill, True), ((0.1 * fill[0], 0.1 * fill[1]), False), (None, False)):
            rows.clear()
            got = build_neighbour_list(pos, gid, 1900, 0.06, inner=0.03, fill=f)
            assert all(np.array_equal(a, b) for a, b in zip(got, ref)), (d, f)
            assert sum(rows) == 1900 and (len(rows) == 1) == one_call, (d, f, rows)
        monkeypatch.setattr(nbmod, "_scan", orig)


def test_two_sub_lists_are_the_single_ones_and_the_caller_s_cell_sort_changes_nothing():
    """``inner = (r1, r2)`` gives, in one scan, the sub-lists that ``inner = r1``
    and ``inner = r2`` give alone (a short capacity guess included); particles
    already in cell order with their ``cell_order`` passed as ``cells`` give
    the lists of the search that sorts them itself (on a longer list's cells
    with every particle owned, the half scan and its transpose: the same arrays)."""
    from mpsmpi.kernels.neighbours import cell_order

    rng = np.random.default_rng(7)
    for d in (2, 3):
        pos = _clustered(rng, d)
        gid = rng.permutation(len(pos))
        both = build_neighbour_list(pos, gid, 1900, 0.06, inner=(0.03, 0.045))
        assert len(both) == 6
        one = build_neighbour_list(pos, gid, 1900, 0.06, inner=0.03)
        two = build_neighbour_list(pos, gid, 1900, 0.06, inner=0.045)
        for a, b in zip(both, one + two[2:]):
            assert np.array_equal(a, b)
        keys, ncell, order = cell_order(pos, gid, 0.06)
        sorted_pos, sorted_gid = pos[order], gid[order]
        plain = build_neighbour_list(sorted_pos, sorted_gid, len(pos), 0.06, inner=(0.03, 0.045))
        given = build_neighbour_list(sorted_pos, sorted_gid, len(pos), 0.06, inner=(0.03, 0.045),
                                     cells=(keys[order], ncell, None))
        assert all(np.array_equal(a, b) for a, b in zip(plain, given))
        # on a longer list's cells (the half scan and its transpose)
        keys, ncell, order = cell_order(pos, gid, 0.09)
        sorted_pos, sorted_gid = pos[order], gid[order]
        plain = build_neighbour_list(sorted_pos, sorted_gid, len(pos), 0.06, inner=(0.03, 0.045), order_cell=0.09)
        given = build_neighbour_list(sorted_pos, sorted_gid, len(pos), 0.06, inner=(0.03, 0.045),
                                     cells=(keys[order], ncell, None), order_cell=0.09)
        assert all(np.array_equal(a, b) for a, b in zip(plain, given))


def _filtered(pos, ptr, idx, n_own, radius, keep=None):
    """Each row of a list restricted to the entries within ``radius`` (and in ``keep``), order kept."""
    rows = []
    for i in range(n_own):
        got = idx[ptr[i]:ptr[i + 1]]
        r = np.sqrt(((pos[got] - pos[i]) ** 2).sum(axis=1))
        sel = r < radius if keep is None else (r < radius) & keep[got]
        rows.append(got[sel])
    return rows


def test_a_short_list_in_the_order_of_a_long_one_is_the_long_one_filtered():
    """``order_cell``: the list within a short cutoff, searched on its own cells, comes in the
    order of the list at the long radius (every kernel's sum the same to the bit), its sub-lists
    too; with halo rows (n_own < n: the counting sort) and without (every row listed: the
    symmetric list's transpose), unsorted input, and with the caller's cell sort."""
    from mpsmpi.kernels.neighbours import cell_order

    rng = np.random.default_rng(8)
    for d in (2, 3):
        pos = _clustered(rng, d)
        gid = rng.permutation(len(pos))
        for n_own in (1900, len(pos)):
            long = build_neighbour_list(pos, gid, n_own, 0.09)
            # 0.04: searched on its own cells and sorted; 0.06: searched on the long cells
            for cut in (0.04, 0.06):
                short = build_neighbour_list(pos, gid, n_own, cut, inner=(0.02, 0.03), order_cell=0.09)
                for k, r in enumerate((cut, 0.02, 0.03)):
                    want = _filtered(pos, long[0], long[1], n_own, r)
                    got = [short[2 * k + 1][short[2 * k][i]:short[2 * k][i + 1]] for i in range(n_own)]
                    assert all(np.array_equal(a, b) for a, b in zip(got, want)), (d, n_own, cut, r)
        # particles in the long grid's cell order, that order passed as cells
        keys, ncell, order = cell_order(pos, gid, 0.09)
        sp, sg = pos[order], gid[order]
        ref = build_neighbour_list(sp, sg, len(pos), 0.04, order_cell=0.09)
        given = build_neighbour_list(sp, sg, len(pos), 0.04, cells=(keys[order], ncell, None), order_cell=0.09)
        assert all(np.array_equal(a, b) for a, b in zip(ref, given))
        want = _filtered(sp, *build_neighbour_list(sp, sg, len(pos), 0.09), len(pos), 0.04)
        assert all(np.array_equal(ref[1][ref[0][i]:ref[0][i + 1]], want[i]) for i in range(len(pos)))


def test_the_surface_list_is_the_full_list_over_the_points():
    """``build_surface_list``: the rows' point entries of the full list at the same cutoff, in
    its order (the height fit's sums unchanged), empty rows elsewhere; halo points included,
    a shorter cutoff in the order of the longer one."""
    from mpsmpi.kernels.neighbours import build_surface_list

    rng = np.random.default_rng(9)
    for d in (2, 3):
        pos = _clustered(rng, d)
        gid = rng.permutation(len(pos))
        n_own = 1900
        rows = rng.uniform(size=n_own) < 0.3
        points = np.where(rng.uniform(size=len(pos)) < 0.4, rng.uniform(0.2, 1.0, len(pos)), 0.0)
        for cutoff, cell in ((0.09, None), (0.06, 0.09)):
            full = build_neighbour_list(pos, gid, n_own, cell or cutoff)
            want = _filtered(pos, full[0], full[1], n_own, cutoff, keep=points > 0)
            ptr, idx = build_surface_list(pos, gid, n_own, rows, points, cutoff, cell)
            assert len(ptr) == n_own + 1
            for i in range(n_own):
                got = idx[ptr[i]:ptr[i + 1]]
                if rows[i]:
                    # a row's own list may hold non-points only if they are rows (rows are listed)
                    assert np.array_equal(got[points[got] > 0], want[i]), (d, cutoff, i)
                else:
                    assert len(got) == 0


def _dense(indptr, cols, vals, n):
    a = np.zeros((n, n))
    for r in range(n):
        a[r, cols[indptr[r]:indptr[r + 1]]] = vals[indptr[r]:indptr[r + 1]]
    return a


@pytest.mark.slow
def test_assembly_with_a_second_pass_equals_the_plain_sum():
    rng = np.random.default_rng(5)
    pos = _clustered(rng)
    n = len(pos)
    kind = np.full(n, FLUID, np.int8)
    kind[rng.random(n) < 0.03] = DUMMY
    row_of = np.full(n, -1, np.int64)
    sel = (kind != DUMMY) & (rng.random(n) < 0.97)
    row_of[sel] = np.arange(sel.sum())
    re, coef = 0.05, 2.0
    ptr, idx = build_neighbour_list(pos, np.arange(n), n, 0.06)
    indptr, cols, vals = assemble_csr(pos, kind, row_of, ptr, idx, re, coef, 0.5, np.int64)
    # in the blob each row has nearly every list entry within re: more than the 0.8 guess
    assert indptr[-1] > 0.8 * len(idx)
    assert len(cols) == indptr[-1] and all(np.all(np.diff(cols[indptr[r]:indptr[r + 1]]) > 0)
                                           for r in range(len(indptr) - 1))
    m = int(sel.sum())
    expect = np.zeros((m, m))
    for i in np.nonzero(sel)[0]:
        ri = row_of[i]
        expect[ri, ri] += 0.5
        for j in idx[ptr[i]:ptr[i + 1]]:
            rij = np.linalg.norm(pos[j] - pos[i])
            if kind[j] == DUMMY or not 0 < rij < re:
                continue
            w = re / rij - 1
            expect[ri, ri] += coef * w
            if row_of[j] >= 0:
                expect[ri, row_of[j]] -= coef * w
    assert np.allclose(_dense(indptr, cols, vals, m), expect, rtol=1e-12, atol=1e-12 * np.abs(expect).max())


def test_row_selected_gradient_is_the_full_one_on_those_rows():
    rng = np.random.default_rng(6)
    pos = _clustered(rng)
    n = len(pos)
    kind = np.full(n, FLUID, np.int8)
    kind[rng.random(n) < 0.1] = DUMMY
    phi = rng.normal(size=n)
    ptr, idx = build_neighbour_list(pos, np.arange(n), n, 0.06)
    mask = np.array([True, True, False])
    rows = np.flatnonzero(rng.random(n) < 0.3)
    for use_min in (False, True):
        full = np.zeros((n, 2))
        gradient_scalar(pos, kind, ptr, idx, phi, 0.05, 2.0, mask, use_min, full)
        assert np.abs(full).max() > 0
        part = np.full((n, 2), 7.0)
        gradient_scalar_rows(rows, pos, kind, ptr, idx, phi, 0.05, 2.0, mask, use_min, part)
        assert np.array_equal(part[rows], full[rows])          # the same bits
        rest = np.ones(n, bool)
        rest[rows] = False
        assert np.all(part[rest] == 7.0)                      # other rows untouched


def test_a_step_does_not_depend_on_the_particles_local_order():
    # the stepper puts each rank's particles in (cell, gid) order first, so a
    # shuffled start (e.g. a resumed run, restored in gid order) steps to the same bits
    from mpi4py import MPI

    from mpsmpi.harness.bench import build_scene
    from mpsmpi.stepper import Simulation

    scene = build_scene("jobs/dam_break.toml", {"l0": 0.008})
    runs = []
    for shuffle in (False, True):
        sim = Simulation(scene, MPI.COMM_SELF)
        sim.step()
        if shuffle:
            sim.parts = sim.parts.take(np.random.default_rng(0).permutation(sim.parts.n))
        for _ in range(3):
            sim.step()
        p = sim.parts.sorted_by_gid()
        runs.append((p.pos, p.vel, p.pressure, sim.diag["kinetic_energy"]))
        sim.ppe.destroy()
    for a, b in zip(*runs):
        assert np.array_equal(a, b)
