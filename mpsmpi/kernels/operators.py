"""MPS weight, particle number density and differential operators.

Koshizuka & Oka (1996), restated in SPEC.md:

    w(r)         = re/r - 1                      (0 < r < re), else 0
    n_i          = sum_{j != i} w(|r_ij|)
    <grad phi>_i = d/n0 sum_j (phi_j - phi_i') r_ij / |r_ij|^2 w(|r_ij|)
    <lap phi>_i  = 2d/(lambda n0) sum_j (phi_j - phi_i) w(|r_ij|)
    <div u>_i    = d/n0 sum_j (u_j - u_i) . r_ij / |r_ij|^2 w(|r_ij|)

with r_ij = r_j - r_i. ``phi_i'`` in the gradient is ``phi_i`` or, for the
pressure gradient, ``min_j phi_j`` over the neighbourhood (the usual shift
that keeps the force repulsive; Koshizuka & Oka 1996). ``mask`` arrays select
which neighbour kinds take part in a sum (index = kind).
"""
import numba as nb
import numpy as np


@nb.njit(cache=True, inline="always")
def weight(r, re):
    """Koshizuka's weight w(r) = re/r - 1 for 0 < r < re (dimensionless)."""
    if r <= 0.0 or r >= re:
        return 0.0
    return re / r - 1.0


@nb.njit(cache=True, inline="always")
def weight_cutoff2(re):
    """A squared distance (m^2) from which on w = 0 for certain: re^2 (1 + 1e-12)
    in floating point. Any r2 at or above it has sqrt(r2) > re after rounding,
    so ``weight`` returns 0 there: a kernel that skips such a list entry before
    its square root and division adds nothing less (the same bits). Why: the
    list reaches re + skin, and 30-40 % of its entries lie in the skin, where
    the square root and the division were taken for a weight of 0 (the PPE
    assembly of the R/l0 = 20 drop ran 8-12 % faster with the test)."""
    return re * re * (1.0 + 1e-12)


@nb.njit(cache=True, inline="always")
def distance2(pos, i, j):
    """|r_j - r_i|^2 (m^2), summed over the axes in order (every kernel's
    distances are the same floating-point operations)."""
    r2 = 0.0
    for a in range(pos.shape[1]):
        dx = pos[j, a] - pos[i, a]
        r2 += dx * dx
    return r2


@nb.njit(cache=True, inline="always")
def offset_from(pos, j, x, y, z, d):
    """(dx, dy, dz, |r|^2) of r = r_j - (x, y, z) (m; components beyond ``d``
    are 0, and so are the unused ones of (x, y, z)): the operations of
    ``distance2``, so the same bits. A kernel that stores inside its pair loop
    reads particle i's coordinates once into (x, y, z) and calls this (the
    compiler cannot hoist them: a store might alias the positions)."""
    dx = pos[j, 0] - x
    r2 = dx * dx
    dy = 0.0
    dz = 0.0
    if d > 1:
        dy = pos[j, 1] - y
        r2 += dy * dy
    if d > 2:
        dz = pos[j, 2] - z
        r2 += dz * dz
    return dx, dy, dz, r2


@nb.njit(cache=True, inline="always")
def coordinates(pos, i, d):
    """(x, y, z) of particle i (m), 0 beyond ``d``."""
    return pos[i, 0], pos[i, 1] if d > 1 else 0.0, pos[i, 2] if d > 2 else 0.0


@nb.njit(cache=True, inline="always")
def pair_offset(pos, i, j, d):
    """(dx, dy, dz, |r_ij|^2) with r_ij = r_j - r_i (m; the components beyond
    ``d`` are 0): the same floating-point operations as ``distance2``, so the
    same bits.

    Why the kernels below are written this way (measured, docs/journal/performance.md
    session 4): a pair loop that accumulates into an output array, or loops
    over a run-time number of axes, runs 2-4x slower than one that keeps its
    sums in local scalars with the dimension a compile-time constant. So each
    kernel has an inlined body taking ``d``, and its entry point calls that
    body with the literal 2 or 3 (numba inlines it, LLVM folds the branches).
    """
    x, y, z = coordinates(pos, i, d)
    return offset_from(pos, j, x, y, z, d)


@nb.njit(cache=True, inline="always")
def store_row(out, i, s0, s1, s2):
    """out[i, :] = (s0, s1, s2)[:out.shape[1]] (the row of a local-scalar sum)."""
    m = out.shape[1]
    out[i, 0] = s0
    if m > 1:
        out[i, 1] = s1
    if m > 2:
        out[i, 2] = s2


@nb.njit(cache=True, inline="always")
def masked_pair_weight(pos, kind, mask, re, i, j):
    """(|r_ij|^2, w(|r_ij|)) (m^2, dimensionless) for a neighbour j whose kind
    has ``mask[kind]``, (0, 0) for any other: a sum over the pairs with w > 0."""
    if not mask[kind[j]]:
        return 0.0, 0.0
    r2 = distance2(pos, i, j)
    return r2, weight(np.sqrt(r2), re)


@nb.njit(cache=True, inline="always")
def clear_row(out, i, sel):
    """Sets row ``i`` of ``out`` (n, m) to 0 and returns ``sel[i]``: the start of
    a kernel that sums into the selected rows only (``if not clear_row(...): continue``)."""
    for a in range(out.shape[1]):
        out[i, a] = 0.0
    return sel[i]


@nb.njit(cache=True, inline="always")
def add_along_pair(pos, i, j, f, out):
    """out_i += f r_ij with r_ij = r_j - r_i (units of f times m), axis by axis:
    the accumulation of every sum of the form sum_j f_ij r_ij."""
    for a in range(pos.shape[1]):
        out[i, a] += f * (pos[j, a] - pos[i, a])


@nb.njit(cache=True, inline="always")
def _number_density(pos, kind, ptr, idx, re, mask, out, d):
    cut2 = weight_cutoff2(re)
    for i in range(len(ptr) - 1):
        s = 0.0
        for p in range(ptr[i], ptr[i + 1]):
            j = idx[p]
            if not mask[kind[j]]:
                continue
            r2 = pair_offset(pos, i, j, d)[3]
            if r2 >= cut2:
                continue         # w = 0 (s + 0 is s: s >= 0 is never -0)
            s += weight(np.sqrt(r2), re)
        out[i] = s


@nb.njit(cache=True)
def number_density(pos, kind, ptr, idx, re, mask, out):
    """n_i for owned particles over neighbours whose kind has ``mask[kind]``."""
    d = pos.shape[1]
    if d == 2:
        _number_density(pos, kind, ptr, idx, re, mask, out, 2)
    elif d == 3:
        _number_density(pos, kind, ptr, idx, re, mask, out, 3)
    else:
        _number_density(pos, kind, ptr, idx, re, mask, out, d)


@nb.njit(cache=True, inline="always")
def _neighbour_count(pos, kind, ptr, idx, radius, mask, out, d):
    r2max = radius * radius
    for i in range(len(ptr) - 1):
        c = 0
        for p in range(ptr[i], ptr[i + 1]):
            j = idx[p]
            if not mask[kind[j]]:
                continue
            if pair_offset(pos, i, j, d)[3] < r2max:
                c += 1
        out[i] = c


@nb.njit(cache=True)
def neighbour_count(pos, kind, ptr, idx, radius, mask, out):
    """Number of neighbours strictly within ``radius`` (step weight)."""
    d = pos.shape[1]
    if d == 2:
        _neighbour_count(pos, kind, ptr, idx, radius, mask, out, 2)
    elif d == 3:
        _neighbour_count(pos, kind, ptr, idx, radius, mask, out, 3)
    else:
        _neighbour_count(pos, kind, ptr, idx, radius, mask, out, d)


@nb.njit(cache=True, inline="always")
def _laplacian_vector(rows, pos, kind, ptr, idx, field, re, coef, mask, out, d, m):
    cut2 = weight_cutoff2(re)
    for k in range(len(rows)):
        i = rows[k]
        # the sums start from out_i: out_i + t_1 + t_2 + ..., the same bits as adding into out
        s0 = out[i, 0]
        s1 = out[i, 1] if m > 1 else 0.0
        s2 = out[i, 2] if m > 2 else 0.0
        for p in range(ptr[i], ptr[i + 1]):
            j = idx[p]
            if not mask[kind[j]]:
                continue
            r2 = pair_offset(pos, i, j, d)[3]
            if r2 >= cut2:
                continue
            w = weight(np.sqrt(r2), re)
            if w == 0.0:
                continue
            s0 += coef * (field[j, 0] - field[i, 0]) * w
            if m > 1:
                s1 += coef * (field[j, 1] - field[i, 1]) * w
            if m > 2:
                s2 += coef * (field[j, 2] - field[i, 2]) * w
        store_row(out, i, s0, s1, s2)


@nb.njit(cache=True)
def laplacian_vector_rows(rows, pos, kind, ptr, idx, field, re, coef, mask, out):
    """``laplacian_vector`` for the owned rows ``rows`` only (the same operations,
    so the same bits); the other rows of ``out`` are left as they are."""
    d = pos.shape[1]
    m = field.shape[1]
    if m > 3:
        raise ValueError("laplacian_vector: the field has more than 3 components")
    if d == 2 and m == 2:
        _laplacian_vector(rows, pos, kind, ptr, idx, field, re, coef, mask, out, 2, 2)
    elif d == 3 and m == 3:
        _laplacian_vector(rows, pos, kind, ptr, idx, field, re, coef, mask, out, 3, 3)
    else:
        _laplacian_vector(rows, pos, kind, ptr, idx, field, re, coef, mask, out, d, m)


@nb.njit(cache=True)
def laplacian_vector(pos, kind, ptr, idx, field, re, coef, mask, out):
    """out_i += coef * sum_j (u_j - u_i) w_ij  (coef = 2d/(lambda n0) times a factor)
    for every owned row i; ``field`` has at most 3 components."""
    laplacian_vector_rows(np.arange(len(ptr) - 1), pos, kind, ptr, idx, field, re, coef, mask, out)


@nb.njit(cache=True, inline="always")
def _gradient_pair(pos, i, j, d, dphi, re, cut2, coef):
    """The pair term coef dphi r_ij/|r_ij|^2 w_ij of the gradient (0 beyond the kernel's reach)."""
    dx, dy, dz, r2 = pair_offset(pos, i, j, d)
    if r2 >= cut2:
        return 0.0, 0.0, 0.0
    w = weight(np.sqrt(r2), re)
    if w == 0.0:
        return 0.0, 0.0, 0.0
    f = coef * dphi * w / r2
    return f * dx, f * dy, f * dz


@nb.njit(cache=True, inline="always")
def _gradient_row(pos, kind, ptr, idx, phi, re, coef, mask, use_min, i, out, d):
    """out_i of ``gradient_scalar`` for the one row ``i`` (the shared loop body)."""
    ref = phi[i]
    if use_min:
        for p in range(ptr[i], ptr[i + 1]):
            j = idx[p]
            if not mask[kind[j]]:
                continue
            if pair_offset(pos, i, j, d)[3] < re * re and phi[j] < ref:
                ref = phi[j]
    g0 = g1 = g2 = 0.0
    cut2 = weight_cutoff2(re)
    for p in range(ptr[i], ptr[i + 1]):
        j = idx[p]
        if not mask[kind[j]]:
            continue
        a0, a1, a2 = _gradient_pair(pos, i, j, d, phi[j] - ref, re, cut2, coef)
        g0 += a0
        g1 += a1
        g2 += a2
    store_row(out, i, g0, g1, g2)


@nb.njit(cache=True, inline="always")
def _gradient_rows(rows, pos, kind, ptr, idx, phi, re, coef, mask, use_min, out, d):
    """The gradient rows ``rows`` (owned local indices)."""
    for k in range(len(rows)):
        _gradient_row(pos, kind, ptr, idx, phi, re, coef, mask, use_min, rows[k], out, d)


@nb.njit(cache=True)
def gradient_scalar_rows(rows, pos, kind, ptr, idx, phi, re, coef, mask, use_min, out):
    """``gradient_scalar`` for the owned rows ``rows`` only (the same operations,
    so the same bits); the other rows of ``out`` are left as they are."""
    d = pos.shape[1]
    if d == 2:
        _gradient_rows(rows, pos, kind, ptr, idx, phi, re, coef, mask, use_min, out, 2)
    elif d == 3:
        _gradient_rows(rows, pos, kind, ptr, idx, phi, re, coef, mask, use_min, out, 3)
    else:
        _gradient_rows(rows, pos, kind, ptr, idx, phi, re, coef, mask, use_min, out, d)


@nb.njit(cache=True)
def repulsive_wall_gradient_rows(rows, pos, kind, ptr, idx, phi, re, coef, out):
    """out_i += coef sum_{wall j} max(phi_j - phi_i, 0) r_ij/|r_ij|^2 w_ij for the owned
    rows ``rows`` (units of phi per metre; wall: kind 1): the wall part of the unshifted
    gradient with only the neighbours that push. Why: a wall particle is not liquid; its
    pressure is the reaction that keeps the liquid out, so one at a lower pressure than a
    free-surface particle (held at its Laplace pressure) must not draw that particle into
    the wall lattice (the receding line's particle at the band's raised pressure sank
    0.5 l0 into the pocket between two wall particles and stayed there while the drop
    left it, docs/journal/contact_line.md section 11)."""
    d = pos.shape[1]
    cut2 = weight_cutoff2(re)
    for k in range(len(rows)):
        i = rows[k]
        for p in range(ptr[i], ptr[i + 1]):
            j = idx[p]
            if kind[j] != 1:
                continue
            dp = phi[j] - phi[i]
            if dp <= 0.0:
                continue
            a0, a1, a2 = _gradient_pair(pos, i, j, d, dp, re, cut2, coef)
            out[i, 0] += a0
            if d > 1:
                out[i, 1] += a1
            if d > 2:
                out[i, 2] += a2


@nb.njit(cache=True)
def gradient_scalar(pos, kind, ptr, idx, phi, re, coef, mask, use_min, out):
    """out_i = coef * sum_j (phi_j - phi_i') r_ij/|r_ij|^2 w_ij, coef = d/n0
    (units of phi per metre), for every owned row i.

    With ``use_min`` the reference value phi_i' is the minimum of phi over i and
    its (masked) neighbours within ``re`` (Koshizuka & Oka 1996).
    """
    gradient_scalar_rows(np.arange(len(ptr) - 1), pos, kind, ptr, idx, phi, re, coef, mask, use_min, out)


@nb.njit(cache=True, inline="always")
def velocity_difference_dot(vel, i, j, dx, dy, dz, d):
    """(u_j - u_i) . r_ij (m^2/s) for the pair offset (dx, dy, dz) = r_j - r_i,
    summed axis by axis from 0 (the divergence and the central viscous form
    share it, so both keep their bits)."""
    dot = (vel[j, 0] - vel[i, 0]) * dx
    if d > 1:
        dot += (vel[j, 1] - vel[i, 1]) * dy
    if d > 2:
        dot += (vel[j, 2] - vel[i, 2]) * dz
    return dot


@nb.njit(cache=True, inline="always")
def _divergence(pos, kind, ptr, idx, vel, re, coef, mask, out, d):
    cut2 = weight_cutoff2(re)
    for i in range(len(ptr) - 1):
        s = 0.0
        for p in range(ptr[i], ptr[i + 1]):
            j = idx[p]
            if not mask[kind[j]]:
                continue
            dx, dy, dz, r2 = pair_offset(pos, i, j, d)
            if r2 >= cut2:
                continue
            dot = velocity_difference_dot(vel, i, j, dx, dy, dz, d)
            w = weight(np.sqrt(r2), re)
            if w == 0.0:
                continue
            s += coef * dot * w / r2
        out[i] = s


@nb.njit(cache=True)
def divergence(pos, kind, ptr, idx, vel, re, coef, mask, out):
    """out_i = coef * sum_j (u_j - u_i).r_ij/|r_ij|^2 w_ij, coef = d/n0 (1/s)."""
    d = pos.shape[1]
    if d == 2:
        _divergence(pos, kind, ptr, idx, vel, re, coef, mask, out, 2)
    elif d == 3:
        _divergence(pos, kind, ptr, idx, vel, re, coef, mask, out, 3)
    else:
        _divergence(pos, kind, ptr, idx, vel, re, coef, mask, out, d)


def lattice_constants(d, re_over_l0, reach=4):
    """n0, lambda/l0^2 and neighbour count of an interior particle of the
    square (d=2) or cubic (d=3) lattice of unit spacing, offsets up to +-reach.

    lambda = sum |r|^2 w / sum w (Koshizuka et al. 1998).
    """
    rng = np.arange(-reach, reach + 1, dtype=np.float64)
    grids = np.meshgrid(*([rng] * d), indexing="ij")
    r = np.sqrt(sum(g ** 2 for g in grids)).ravel()
    r = r[(r > 0) & (r < re_over_l0)]
    w = re_over_l0 / r - 1.0
    return float(w.sum()), float((r ** 2 * w).sum() / w.sum()), int(len(r))
