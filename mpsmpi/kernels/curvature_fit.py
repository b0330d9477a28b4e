"""Curvature and normal of the free surface from the particle positions
themselves: a smooth colour-gradient normal and a least-squares fit of the
surface particles around each surface particle.

Why not the number-density curvature alone: the count-based curvature of
SPEC.md reads the curvature from a count deficit of ~0.4 particles (R = 20
l0), so a 1 % density change or a 0.05 l0 shear of the lattice moves it by
1/R or more; in a moving droplet the CSF force then changes sign and pumps
energy into the surface (measured: kappa R went from +0.9 to -5 within 12
steps of a mode-2 oscillation). A fit of the surface particles' positions
does not see the density at all.

Normal (outward unit, dense -> sparse), continuous in the positions:
    g_i = sum_j w(r_ij) r_ij / |r_ij|  (masked neighbours, MPS weight, radius re),
    n_i = -g_i / |g_i|.
Curvature (total curvature, 1/R in 2D, 1/R1 + 1/R2 in 3D; > 0 convex):
in the frame of i (tangents t, normal n) fit the surface particles j within
``radius`` (i included) by  eta = a + b.xi + xi^T C xi  with weights
(1 - r/radius)^2, then  kappa = -2 tr(C) / (1 + |b|^2)^{3/2}  (2D: C = c).
The fit points are all surface particles, or (option) only the outermost
layer (``outermost_surface``, ``fitted_curvature_points``), whose curvature
the particles below it then take (``spread_from_points``).
"""
import math

import numba as nb
import numpy as np

from .operators import coordinates, distance2, offset_from, store_row, weight_cutoff2


@nb.njit(cache=True, inline="always")
def colour_pair(dx, dy, dz, r2, re, cut2, g0, g1, g2, d):
    """(g0, g1, g2) + w(r) r_ij / r for one masked neighbour at r_ij = (dx, dy, dz), |r_ij|^2 = r2
    (m), w = re/r - 1 within re (``cut2 = weight_cutoff2(re)``): the colour gradient's term, in the
    order ``_colour_normal`` and ``csf.normals_and_delta`` both add it."""
    if r2 >= cut2:
        return g0, g1, g2     # r >= re for certain (the list reaches beyond re_st)
    r = math.sqrt(r2)
    if r >= re or r == 0.0:
        return g0, g1, g2
    w = re / r - 1.0
    g0 += w * dx / r
    if d > 1:
        g1 += w * dy / r
    if d > 2:
        g2 += w * dz / r
    return g0, g1, g2


@nb.njit(cache=True, inline="always")
def outward_unit(g0, g1, g2, d):
    """-g/|g| (0 where g = 0): the colour normal from its gradient sum."""
    s = g0 * g0
    if d > 1:
        s += g1 * g1
    if d > 2:
        s += g2 * g2
    if s > 0.0:
        s = -1.0 / math.sqrt(s)
        g0 *= s
        g1 *= s
        g2 *= s
    return g0, g1, g2


@nb.njit(cache=True, inline="always")
def _colour_normal(pos, kind, ptr, idx, re, mask, sel, out, d):
    cut2 = weight_cutoff2(re)
    for i in range(len(ptr) - 1):
        # the sums in local scalars, from 0 as into out[i] before: the same bits, without a
        # store per pair (the compiler cannot keep out[i] in a register: it may alias pos)
        g0 = g1 = g2 = 0.0
        if sel[i]:
            x, y, z = coordinates(pos, i, d)
            for q in range(ptr[i], ptr[i + 1]):
                j = idx[q]
                if not mask[kind[j]]:
                    continue
                dx, dy, dz, r2 = offset_from(pos, j, x, y, z, d)
                g0, g1, g2 = colour_pair(dx, dy, dz, r2, re, cut2, g0, g1, g2, d)
        g0, g1, g2 = outward_unit(g0, g1, g2, d)
        store_row(out, i, g0, g1, g2)


@nb.njit(cache=True)
def colour_normal(pos, kind, ptr, idx, re, mask, sel, out):
    """Outward unit normal n_i = -g_i/|g_i|, g_i = sum_j w(r) r_ij/r (0 where unselected).
    (Dimension as a literal, as in kernels/operators.py.)"""
    d = pos.shape[1]
    if d == 2:
        _colour_normal(pos, kind, ptr, idx, re, mask, sel, out, 2)
    elif d == 3:
        _colour_normal(pos, kind, ptr, idx, re, mask, sel, out, 3)
    else:
        _colour_normal(pos, kind, ptr, idx, re, mask, sel, out, d)


@nb.njit(cache=True)
def _eliminate(M, v, x):
    """Gaussian elimination with partial pivoting of M x = v in place (M and v are overwritten,
    x the solution); returns ok (False on a pivot below 1e-14: x then not written)."""
    n = len(v)
    for k in range(n):
        p = k
        for r in range(k + 1, n):
            if abs(M[r, k]) > abs(M[p, k]):
                p = r
        if abs(M[p, k]) < 1e-14:
            return False
        if p != k:
            for c in range(n):
                M[k, c], M[p, c] = M[p, c], M[k, c]
            v[k], v[p] = v[p], v[k]
        for r in range(k + 1, n):
            f = M[r, k] / M[k, k]
            for c in range(k, n):
                M[r, c] -= f * M[k, c]
            v[r] -= f * v[k]
    for k in range(n - 1, -1, -1):
        s = v[k]
        for c in range(k + 1, n):
            s -= M[k, c] * x[c]
        x[k] = s / M[k, k]
    return True


@nb.njit(cache=True)
def _solve(A, b):
    """Gaussian elimination with partial pivoting; returns (x, ok)."""
    M = A.copy()
    v = b.copy()
    x = np.zeros(len(b))
    if not _eliminate(M, v, x):
        return v, False
    return x, True


@nb.njit(cache=True)
def _solve_into(A, b, M, v, x):
    """``_solve`` into the caller's work arrays M (n, n), v (n) and the solution x (n), kept over a
    kernel's rows: the fits solve one small system per surface particle, and its three arrays were a
    sixth of the 2D fit's time (session s24-small). Returns ok."""
    n = len(b)
    for r in range(n):
        v[r] = b[r]
        for c in range(n):
            M[r, c] = A[r, c]
    return _eliminate(M, v, x)


@nb.njit(cache=True)
def quadric_basis(phi, xi1, xi2):
    """phi = (1, xi1, xi2, xi1^2, xi1 xi2, xi2^2): the 3D fits' quadric over the tangent plane."""
    phi[0] = 1.0
    phi[1] = xi1
    phi[2] = xi2
    phi[3] = xi1 * xi1
    phi[4] = xi1 * xi2
    phi[5] = xi2 * xi2


@nb.njit(cache=True)
def tangent_frame(n, d):
    """Unit tangents (t1, t2) of the unit normal n (t2 = 0 in 2D): the frame of the height fits."""
    t1 = np.zeros(d)
    t2 = np.zeros(d)
    tangent_frame_into(n, d, t1, t2)
    return t1, t2


@nb.njit(cache=True)
def tangent_frame_into(n, d, t1, t2):
    """``tangent_frame`` into the caller's t1, t2 (d), for a kernel that keeps them over its rows
    (t2 must hold zeros in 2D, where it is not written)."""
    if d == 2:
        t1[0] = -n[1]
        t1[1] = n[0]
        return
    ax = 0 if abs(n[0]) < 0.9 else 1
    e0 = 1.0 if ax == 0 else 0.0
    e1 = 1.0 if ax == 1 else 0.0
    e2 = 0.0
    t1[0] = n[1] * e2 - n[2] * e1
    t1[1] = n[2] * e0 - n[0] * e2
    t1[2] = n[0] * e1 - n[1] * e0
    s = math.sqrt(t1[0] ** 2 + t1[1] ** 2 + t1[2] ** 2)
    for a in range(3):
        t1[a] /= s
    t2[0] = n[1] * t1[2] - n[2] * t1[1]
    t2[1] = n[2] * t1[0] - n[0] * t1[2]
    t2[2] = n[0] * t1[1] - n[1] * t1[0]


@nb.njit(cache=True)
def fitted_graph(x, n, t1, t2, scale, kmax, nfit_row):
    """Curvature (1/m, clipped to +-kmax) at xi = 0 of the fitted graph
    eta = x0 + x1 xi1 (+ x2 xi2) + quadratic terms (xi, eta in units of
    ``scale``, m; 2D: x2 the xi^2 coefficient; 3D: x3, x5 those of xi1^2,
    xi2^2), kappa = -2 tr(C) / (1 + |b|^2)^(3/2) / scale, and its outward unit
    normal (n - b1 t1 - b2 t2)/|..| written into ``nfit_row``."""
    d = len(n)
    if d == 2:
        k = -2.0 * x[2] / (1.0 + x[1] * x[1]) ** 1.5
    else:
        k = -2.0 * (x[3] + x[5]) / (1.0 + x[1] * x[1] + x[2] * x[2]) ** 1.5
    k /= scale
    s = 0.0
    for a in range(d):
        v = n[a] - x[1] * t1[a]
        if d == 3:
            v -= x[2] * t2[a]
        nfit_row[a] = v
        s += v * v
    s = math.sqrt(s)
    for a in range(d):
        nfit_row[a] /= s
    return min(max(k, -kmax), kmax)


@nb.njit(cache=True)
def fitted_curvature(pos, ptr, idx, normal_all, surf, radius, kmax, ghosts, n_ghost, out):
    """kappa_i (1/m) from the weighted quadratic fit of the surface particles.

    ``surf`` and ``normal_all`` must cover the halo (length n_local); owned
    particles that are not surface, or whose fit is degenerate, get 0.
    ``ghosts[i, :n_ghost[i]]`` are extra fit points of particle i (the
    wetting model's continuation of the interface into a wall).
    """
    nfit = np.zeros((len(ptr) - 1, pos.shape[1]))
    fitted_curvature_normal(pos, ptr, idx, normal_all, surf, radius, kmax, ghosts, n_ghost, out, nfit)


@nb.njit(cache=True)
def outermost_surface(pos, kind, ptr, idx, normal, surf, depth, width, out):
    """out_i = surf_i and no fluid particle lies beyond i along its normal:
    no fluid j with (x_j - x_i).n_i > depth and |(x_j - x_i) - ((x_j - x_i).n_i) n_i| < width (m).

    Why: the PND test flags a shell of surface particles whose thickness
    follows the local strain (a stretching flow pulls the lattice apart
    along the normal and flags 2 layers where a compressed surface flags
    one); a fit through the whole shell then reads its thickness variation
    as (false) curvature -- on the 3D mode-2 drop it flattened the poles and
    cancelled the restoring force (docs/journal/3d.md). The particle with nothing
    beyond it in a cylinder of radius ``width`` along its normal is the top
    of its lattice column: one layer, whatever the shell's thickness. With
    depth = l0/2 and width = 0.85 l0 the selected particles lie within
    max_a |n_a| l0 (the column step along the normal's dominant axis) of the
    top on 2D planes at any angle and on 3D planes of normal (0,0,1),
    (0,1,1), (1,1,1) and generic ones (tests/test_surface_kernels.py,
    tests/test_3d_surface.py). Measured in the mode-2 drops it is not better
    in 2D and not enough in 3D, so it is the option ``fit_points = "outer"``
    (docs/journal/surface_tension.md section 0, docs/journal/3d.md).
    ``normal`` covers the owned particles; halo particles can only be j.
    """
    for i in range(len(ptr) - 1):
        out[i] = surf[i] and column_top(pos, kind, ptr, idx, normal, i, width) <= depth


@nb.njit(cache=True)
def column_top(pos, kind, ptr, idx, normal, i, width):
    """max(0, max_j (x_j - x_i).n_i) over the fluid neighbours j of i within a cylinder of
    radius ``width`` (m) about i's normal ``normal[i]``: how far the top of i's column lies above it (m)."""
    top = 0.0
    for q in range(ptr[i], ptr[i + 1]):
        j = idx[q]
        if kind[j] != 0:
            continue
        top = column_step(pos, normal, i, j, width, top)
    return top


@nb.njit(cache=True, inline="always")
def column_step(pos, normal, i, j, width, top):
    """max(top, (x_j - x_i).n_i) if j lies within the cylinder of radius ``width`` (m) about
    i's normal (|x_j - x_i|^2 - eta^2 < width^2), else ``top`` (m): one candidate of ``column_top``."""
    eta = 0.0
    r2 = 0.0
    for a in range(pos.shape[1]):
        dx = pos[j, a] - pos[i, a]
        eta += dx * normal[i, a]
        r2 += dx * dx
    if eta > top and r2 - eta * eta < width * width:
        return eta
    return top


@nb.njit(cache=True)
def surface_fade_weight(pnd, n0, beta, fade, surf, out):
    """Fit/smoothing weight of a flagged particle, out_i = clip((beta - n_i/n0)/fade, 0, 1)
    (dimensionless; 0 where not ``surf``).

    It rises from 0 at the PND threshold of the surface flag (n_i = beta n0)
    to 1 at n_i = (beta - fade) n0, so a particle crossing the threshold
    enters (leaves) the curvature fit and its smoothing with weight 0: the
    fitted curvature is continuous in the positions across a flag flip.
    """
    for i in range(len(out)):
        w = 0.0
        if surf[i]:
            w = min(max((beta - pnd[i] / n0) / fade, 0.0), 1.0)
        out[i] = w


@nb.njit(cache=True)
def spread_from_points(pos, ptr, idx, field, surf, pts, radius, out):
    """out_i = sum_j w_ij p_j f_j / sum_j w_ij p_j over the points j (p_j > 0)
    within ``radius`` of i (i included with w_ii = 1 if it is a point),
    w = 1 - r/radius, for every i in ``surf``; 0 where no point is near or i
    is not in ``surf``.

    ``pts`` is a mask (p_j = 1) or a point weight in [0, 1] (``surface_fade``:
    a particle entering the surface set enters the average with p -> 0).
    Gives the surface particles under the outermost layer the curvature of
    the outer interface above them. ``field`` and ``pts`` cover the halo.
    Several passes over the same points take the weights once
    (``spread_weights``, then ``spread_with_weights`` per pass: the same bits).
    """
    wptr, wj, ww = spread_weights(pos, ptr, idx, surf, pts, radius)
    spread_with_weights(wptr, wj, ww, field, surf, pts, out)


@nb.njit(cache=True)
def spread_weights(pos, ptr, idx, surf, pts, radius):
    """(wptr, wj, ww): per owned row i in ``surf`` its points j within ``radius``
    (p_j > 0) in list order and their weights (1 - r_ij/radius) p_j, as CSR
    (rows not in ``surf`` are empty): the geometry of ``spread_from_points``,
    which a smoothing of several passes over the same points needs once."""
    n = len(ptr) - 1
    cap = 0
    for i in range(n):
        if surf[i]:
            cap += ptr[i + 1] - ptr[i]
    wptr = np.zeros(n + 1, np.int64)
    wj = np.empty(cap, np.int64)
    ww = np.empty(cap)
    r2max = radius * radius
    m = 0
    for i in range(n):
        if surf[i]:
            for q in range(ptr[i], ptr[i + 1]):
                j = idx[q]
                pj = pts[j] * 1.0
                if pj <= 0.0:
                    continue
                r2 = distance2(pos, i, j)
                if r2 < r2max:
                    wj[m] = j
                    ww[m] = (1.0 - math.sqrt(r2) / radius) * pj
                    m += 1
        wptr[i + 1] = m
    return wptr, wj, ww


@nb.njit(cache=True, inline="always")
def _weighted_mean(wptr, wj, ww, field, pts, i):
    """(p_i field_i + sum_q w_q field_j) / (p_i + sum_q w_q) over row i of ``spread_weights``
    (p_i counted where > 0), 0 where the weights sum to no more than 0."""
    s = 0.0
    ws = 0.0
    pi = pts[i] * 1.0
    if pi > 0.0:
        s = pi * field[i]
        ws = pi
    for q in range(wptr[i], wptr[i + 1]):
        w = ww[q]
        s += w * field[wj[q]]
        ws += w
    return s / ws if ws > 0.0 else 0.0


@nb.njit(cache=True)
def spread_with_weights(wptr, wj, ww, field, surf, pts, out):
    """``spread_from_points`` of ``field`` with the weights of ``spread_weights``."""
    for i in range(len(wptr) - 1):
        out[i] = _weighted_mean(wptr, wj, ww, field, pts, i) if surf[i] else 0.0


@nb.njit(cache=True)
def spread_keeping(wptr, wj, ww, field, surf, pts, keep, out):
    """One smoothing pass of weighted points: out_i = field_i on the ``keep`` rows, else the
    ``spread_with_weights`` mean of ``field`` (0 off ``surf``), the same operations: the pass
    and its ``np.where`` in one call (``smoothing.WeightedPoints``, 4-8 passes a step)."""
    for i in range(len(wptr) - 1):
        if keep[i]:
            out[i] = field[i]
        else:
            out[i] = _weighted_mean(wptr, wj, ww, field, pts, i) if surf[i] else 0.0


@nb.njit(cache=True)
def weightless_rows(wptr, ww, surf, pts, out):
    """out_i = ``surf``_i and no weight at i: its own p_i and the weights of ``spread_weights`` sum
    to no more than 0 (the rows a weighted smoothing leaves as they are; the sum as
    ``spread_with_weights`` takes it, where such a row's mean of ones is 0 and any other's 1)."""
    for i in range(len(wptr) - 1):
        ws = 0.0
        pi = pts[i] * 1.0
        if pi > 0.0:
            ws = pi
        for q in range(wptr[i], wptr[i + 1]):
            ws += ww[q]
        out[i] = surf[i] and not ws > 0.0


@nb.njit(cache=True)
def fitted_curvature_normal(pos, ptr, idx, normal_all, surf, radius, kmax, ghosts, n_ghost, out, nfit):
    """``fitted_curvature`` that also returns the fitted outward unit normal.

    The fit eta = a + b.xi + xi^T C xi (frame of the colour normal n, tangents
    t) has the surface normal n_fit = (n - b_1 t_1 - b_2 t_2)/|..| at xi = 0:
    the normal of the fitted surface rather than of the (wall-biased) colour.
    Where the fit is degenerate nfit is the colour normal (0 if unselected).
    """
    fitted_curvature_points(pos, ptr, idx, normal_all, surf, surf, radius, kmax, ghosts, n_ghost, out, nfit)


@nb.njit(cache=True)
def fitted_curvature_points(pos, ptr, idx, normal_all, surf, pts, radius, kmax, ghosts, n_ghost, out, nfit):
    """``fitted_curvature_normal`` for the surface particles ``surf`` with
    the fit points restricted to ``pts`` (e.g. ``outermost_surface``; both
    cover the halo). A surface particle not in ``pts`` gets the curvature of
    the fitted surface above it (xi = 0 in its tangent frame). ``pts`` may
    also be a point weight p_j in [0, 1] that multiplies the fit weight
    (``surface_fade``); points with p_j = 0 are left out.
    """
    d = pos.shape[1]
    nb_ = 3 if d == 2 else 6
    # the rows' work arrays once (each row sets what it reads: A and rhs from 0, phi per point)
    t1 = np.zeros(d)
    t2 = np.zeros(d)
    A = np.zeros((nb_, nb_))
    rhs = np.zeros(nb_)
    phi = np.zeros(nb_)
    M = np.empty((nb_, nb_))
    v = np.empty(nb_)
    x = np.empty(nb_)
    for i in range(len(ptr) - 1):
        out[i] = 0.0
        for a in range(d):
            nfit[i, a] = normal_all[i, a] if surf[i] else 0.0
        if not surf[i]:
            continue
        n = normal_all[i]
        nn = 0.0
        for a in range(d):
            nn += n[a] * n[a]
        if nn < 0.5:
            continue
        tangent_frame_into(n, d, t1, t2)
        A[:, :] = 0.0
        rhs[:] = 0.0
        count = 0
        ng = n_ghost[i]
        for q in range(ptr[i] - 1 - ng, ptr[i + 1]):
            is_ghost = q < ptr[i] - 1
            j = i if (q == ptr[i] - 1 or is_ghost) else idx[q]
            pj = 1.0 if is_ghost else pts[j] * 1.0
            if pj <= 0.0:
                continue
            r2 = 0.0
            xi1 = 0.0
            xi2 = 0.0
            eta = 0.0
            for a in range(d):
                if is_ghost:
                    dx = ghosts[i, ptr[i] - 1 - q - 1, a] - pos[i, a]
                else:
                    dx = pos[j, a] - pos[i, a]
                r2 += dx * dx
                xi1 += dx * t1[a]
                xi2 += dx * t2[a]
                eta += dx * n[a]
            if r2 >= radius * radius:
                continue
            # fit in units of the radius: keeps the normal equations well scaled
            xi1 /= radius
            xi2 /= radius
            eta /= radius
            # a surface particle facing the other way (the far side of a thin film) is not this surface
            dot = 1.0
            if not is_ghost:
                dot = 0.0
                for a in range(d):
                    dot += normal_all[j, a] * n[a]
            if dot < 0.0:
                continue
            w = (1.0 - math.sqrt(r2) / radius) ** 2 * pj
            if d == 2:
                phi[0] = 1.0
                phi[1] = xi1
                phi[2] = xi1 * xi1
            else:
                quadric_basis(phi, xi1, xi2)
            for r in range(nb_):
                rhs[r] += w * phi[r] * eta
                for c in range(nb_):
                    A[r, c] += w * phi[r] * phi[c]
            count += 1
        if count < nb_ + 1:
            continue
        if not _solve_into(A, rhs, M, v, x):
            continue
        out[i] = fitted_graph(x, n, t1, t2, radius, kmax, nfit[i])


@nb.njit(cache=True)
def nearest_wall(pos, kind, wall_normal, ptr, idx, i, band, l0):
    """(j, h): the wall particle j within ``band`` of i with the smallest normal
    distance, and i's height h above that wall's surface (half a spacing in
    front of the first wall layer), m. j = -1 when no wall is near."""
    d = pos.shape[1]
    best = 1e300
    bj = -1
    for q in range(ptr[i], ptr[i + 1]):
        j = idx[q]
        if kind[j] != 1:
            continue
        dn = 0.0
        r2 = 0.0
        for a in range(d):
            dx = pos[i, a] - pos[j, a]
            dn += dx * wall_normal[j, a]
            r2 += dx * dx
        if r2 < band * band and dn < best:
            best = dn
            bj = j
    return bj, best - 0.5 * l0


@nb.njit(cache=True)
def local_contact_angle(pos, kind, wall_normal, ptr, idx, nfit, kappa, sel, band, l0, theta_w, psi):
    """Per near-wall surface particle: the contact angle its fitted interface
    implies at the wall, theta_w (rad), and its band weight psi (1/m).

    theta_i = arccos(n_fit,i . n_w) is the angle (inside the liquid) between
    the wall and the fitted interface at i; carried down to the wall along
    the interface, theta_w = theta_i + kappa_i h_i / sin(theta_i) (the tangent
    of a convex cap turns by kappa_m ds, ds = dh / sin theta; theta_w clipped to
    [0, pi]). kappa_m is the curvature of the interface's meridian (the
    section normal to the wall): kappa in 2D, kappa/2 in 3D, where kappa is
    the total curvature and the sessile cap a sphere (both principal
    curvatures equal; with the total curvature the 3D angle read kappa h /
    (2 sin theta) too high, 20 deg at h = 3 l0 on a 60 deg cap of R = 10 l0).
    h_i is the height above the first fluid layer (nearest wall surface
    minus l0/2); psi = 2 (1 - h/band)/band sin(theta_i) on 0 <= h < band
    (int psi ds = 1 along the interface), 0 elsewhere (theta_w = 0 there).
    """
    d = pos.shape[1]
    kc = 2.0 / l0
    for i in range(len(ptr) - 1):
        theta_w[i] = 0.0
        psi[i] = 0.0
        if not sel[i]:
            continue
        bj, h = nearest_wall(pos, kind, wall_normal, ptr, idx, i, band + l0, l0)
        if bj < 0:
            continue
        h = max(h - 0.5 * l0, 0.0)
        if h >= band:
            continue
        c = 0.0
        for a in range(d):
            c += nfit[i, a] * wall_normal[bj, a]
        c = min(max(c, -1.0), 1.0)
        th = math.acos(c)
        st = max(math.sin(th), 0.1)
        k = min(max(kappa[i], -kc), kc) / (d - 1)
        theta_w[i] = min(max(th + k * h / st, 0.0), math.pi)
        psi[i] = 2.0 * (1.0 - h / band) / band * st


@nb.njit(cache=True)
def wall_height(pos, kind, wall_normal, ptr, idx, sel, band, l0, out):
    """Height h_i (m) of the selected particles above the first fluid layer
    of the nearest wall (as in ``local_contact_angle``); 1e300 where no wall
    is within ``band`` + l0 or i is not selected."""
    for i in range(len(ptr) - 1):
        out[i] = 1e300
        if not sel[i]:
            continue
        bj, h = nearest_wall(pos, kind, wall_normal, ptr, idx, i, band + l0, l0)
        if bj >= 0:
            out[i] = max(h - 0.5 * l0, 0.0)


@nb.njit(cache=True)
def contact_line_drag(pos, vel, kind, wall_normal, ptr, idx, psi, coef, dt, band, l0):
    """Implicit drag of the wall band's velocity in the wall's plane (in place):
    u_par <- u_par / (1 + dt coef psi_i) for the owned particles with psi_i > 0,
    u_par = u - (u.n_w) n_w with n_w the nearest wall's normal (coef in m/s per
    unit psi, i.e. zeta / (rho l0))."""
    d = pos.shape[1]
    for i in range(len(psi)):
        if psi[i] <= 0.0:
            continue
        bj, h = nearest_wall(pos, kind, wall_normal, ptr, idx, i, band + l0, l0)
        if bj < 0:
            continue
        un = 0.0
        for a in range(d):
            un += vel[i, a] * wall_normal[bj, a]
        f = 1.0 / (1.0 + dt * coef * psi[i])
        for a in range(d):
            vn = un * wall_normal[bj, a]
            vel[i, a] = vn + f * (vel[i, a] - vn)


@nb.njit(cache=True)
def lowest_in_band(pos, ptr, idx, band, src, height, value, radius, height_out, value_out):
    """One pass of handing a source's values down a wall band: particle i of
    ``band`` takes (height, value[j, :]) of the source j within ``radius`` of
    it (i included) with the smallest height. ``band``, ``src``, ``height``,
    ``value`` cover the halo, the outputs the owned particles (height_out =
    1e300 and value_out = value where no source is near).

    Repeated (with a halo exchange between passes, the new holders joining the
    sources) it carries the values of the nearest source of a connected band
    to all of it, ``radius`` per pass: along a 30 deg interface the 3.1 l0
    band is 6.2 l0 long, more than one neighbour radius.
    """
    r2max = radius * radius
    m = value.shape[1]
    for i in range(len(ptr) - 1):
        height_out[i] = height[i] if src[i] else 1e300
        for c in range(m):
            value_out[i, c] = value[i, c]
        if not band[i]:
            continue
        for q in range(ptr[i], ptr[i + 1]):
            j = idx[q]
            if not src[j] or height[j] >= height_out[i]:
                continue
            if distance2(pos, i, j) < r2max:
                height_out[i] = height[j]
                for c in range(m):
                    value_out[i, c] = value[j, c]


@nb.njit(cache=True)
def young_contact_curvature(theta_w, psi, theta0, out):
    """Curvature added near a wall so that the surface pressure carries the
    unbalanced Young force of the contact line (1/m).

    Young's condition as a force: a contact line at angle theta (inside the
    liquid) feels sigma (cos theta0 - cos theta) along the wall per unit
    length. A pressure jump sigma dkappa spread over the interface next to
    the wall exerts sigma int dkappa ds; a kink of the interface from theta
    to theta0 at the wall has int dkappa ds = theta0 - theta (its tangential
    part is the Young force to first order). So near-wall surface particles get

        dkappa_i = (theta0 - theta_w,i) psi_i,    int psi ds = 1,

    with theta_w, psi from ``local_contact_angle`` (per particle: averaging
    theta_w over the band's neighbours was measured to be worse, see
    docs/journal/surface_tension.md). At theta = theta0 the term vanishes, so the
    equilibrium angle does not depend on its strength. theta0 in rad.
    """
    for i in range(len(psi)):
        out[i] = (theta0 - theta_w[i]) * psi[i] if psi[i] > 0.0 else 0.0


@nb.njit(cache=True)
def wetting_normals(pos, kind, wall_normal, ptr, idx, normal, sel, theta0, band, l0, out):
    """Blend the outward normal towards n_w cos(theta0) + t_w sin(theta0) near walls.

    Within ``band`` (m) of a wall (distance from ``nearest_wall``) the normal
    of a selected particle becomes the unit vector along
    (1 - w) n_i + w (n_w cos theta0 + t_w sin theta0), w = 1 - dist/band,
    t_w the unit tangential part of n_i (the study's wetting model; theta0
    in rad). Other rows are copied. Returns the number of normals changed.
    """
    d = pos.shape[1]
    changed = 0
    for i in range(len(ptr) - 1):
        for a in range(d):
            out[i, a] = normal[i, a]
        if not sel[i]:
            continue
        bj, dist = nearest_wall(pos, kind, wall_normal, ptr, idx, i, band, l0)
        if bj < 0 or dist >= band:
            continue
        wgt = 1.0 - max(dist, 0.0) / band
        nw = wall_normal[bj]
        dot = 0.0
        for a in range(d):
            dot += normal[i, a] * nw[a]
        tn = 0.0
        t = np.zeros(d)
        for a in range(d):
            t[a] = normal[i, a] - dot * nw[a]
            tn += t[a] * t[a]
        if tn < 1e-24:
            continue
        tn = math.sqrt(tn)
        s = 0.0
        for a in range(d):
            v = (1.0 - wgt) * normal[i, a] + wgt * (nw[a] * math.cos(theta0) + t[a] / tn * math.sin(theta0))
            out[i, a] = v
            s += v * v
        s = math.sqrt(s)
        for a in range(d):
            out[i, a] /= s
        changed += 1
    return changed
