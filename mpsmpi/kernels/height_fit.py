"""Curvature of the free surface from a height function fitted to the flagged
surface particles, with a per-particle fit radius (the estimator of
``surface_tension.curvature = "height_fit"``).

In the frame of particle i (outward normal n_i, tangent xi, scaled by the fit
radius h_i) the surface particles j within h_i are fitted by weighted least
squares with the polynomial height

    eta(xi) = sum_{k=0..p} c_k xi^k            (2D, p = 2, 3 or 4)
    eta(xi) = a + b.xi + xi^T C xi             (3D, p = 2)

weights w_j = (1 - r_ij/h_i)^2, every flagged point with weight 1 (no PND
fade: a fade weight correlates with the local curvature and biases the mode,
docs/journal/convergence.md section 1). The curvature at xi = 0 of the graph
(> 0 convex; 1/R in 2D, 1/R1 + 1/R2 in 3D):

    kappa = -2 c_2 / (1 + c_1^2)^(3/2) / h        (2D)
    kappa = -2 tr(C) / (1 + |b|^2)^(3/2) / h      (3D, small-slope form as in kernels.curvature_fit)

Why a radius per particle: the fit's error has two parts, the staircase noise
of the lattice points, ~ l0 / h^2, and the truncation bias of the polynomial,
~ h^p / R^(p+1) (for p = 2 the xi^4 term of a circle). Both fall with l0 only
when h grows in units of l0 as l0 falls; with h fixed in l0 (the ``fit``
estimator) the noise grows as 1/l0 relative to 1/R (measured,
docs/journal/convergence.md sections 1 and 7). p = 4 cancels the xi^4 bias
(the next term is h^4 / R^5), so a larger h is allowed at the same bias.

Units: positions and radii in m, kappa in 1/m.
"""
import math

import numba as nb
import numpy as np

from .curvature_fit import _solve, _solve_into, fitted_graph, quadric_basis, tangent_frame, tangent_frame_into


@nb.njit(cache=True)
def tangent_coords(pos, i, j, n, t1, t2, d):
    """(r^2, xi1, xi2, eta) of point j about particle i (m^2, m): the squared distance, the
    coordinates along the tangent frame t1, t2 and the height along the normal n."""
    r2 = 0.0
    xi1 = 0.0
    xi2 = 0.0
    eta = 0.0
    for a in range(d):
        dx = pos[j, a] - pos[i, a]
        r2 += dx * dx
        xi1 += dx * t1[a]
        xi2 += dx * t2[a]
        eta += dx * n[a]
    return r2, xi1, xi2, eta


@nb.njit(cache=True)
def height_fit_curvature(pos, ptr, idx, normal_all, surf, pts, radius, degree, kmax, out, nfit, quartic, offset):
    """kappa_i (1/m, clipped to +-kmax) and the fitted outward unit normal of the owned particles in ``surf``.

    ``surf`` (the targets), ``pts`` (the point weights p_j in [0, 1] that
    multiply the fit weight: 1 on the flagged particles, or their PND fade so
    a particle enters the fit continuously; p_j = 0 is no point) and
    ``normal_all`` cover the halo (length n_local), ``radius`` (m, h_i) the
    owned particles; the neighbour list must reach max h_i.
    ``degree`` p of the 2D height polynomial (2..4; 3D uses 2).
    ``quartic``: g_i, how much of a quartic height term xi^4 (xi in units
    of h) the fit reads into its xi^2 coefficient (the xi^2 row of A^-1 m4,
    m4 = sum w phi |xi|^4; 3D: the sum of the two xi^2 rows); 0 where degenerate
    or p = 4 (the fit carries xi^4 itself). ``height_fit_correction`` uses it.
    ``offset``: the fitted curve's height over particle i's own point at xi = 0,
    x0 h (m, > 0 outward along n_i; 0 where degenerate): how far beyond the
    point the curve the curvature is read on passes. A surface
    particle facing the other way (n_j . n_i < 0: the far side of a thin
    film) is not a point of i's surface. Degenerate fits (fewer than p + 2
    points, a singular system) give kappa = 0 and the colour normal.
    """
    d = pos.shape[1]
    nb_ = degree + 1 if d == 2 else 6
    phi = np.zeros(nb_)
    # the rows' work arrays once (each row sets what it reads; as in curvature_fit.fitted_curvature_points)
    t1 = np.zeros(d)
    t2 = np.zeros(d)
    A = np.zeros((nb_, nb_))
    rhs = np.zeros(nb_)
    m4 = np.zeros(nb_)      # sum w phi |xi|^4: the circle's quartic term as the fit sees it
    work_m = np.empty((nb_, nb_))
    work_v = np.empty(nb_)
    x = np.empty(nb_)
    g = np.empty(nb_)
    for i in range(len(ptr) - 1):
        out[i] = 0.0
        quartic[i] = 0.0
        offset[i] = 0.0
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
        h = radius[i]
        tangent_frame_into(n, d, t1, t2)
        A[:, :] = 0.0
        rhs[:] = 0.0
        m4[:] = 0.0
        count = 0
        for q in range(ptr[i] - 1, ptr[i + 1]):
            j = i if q == ptr[i] - 1 else idx[q]
            pj = pts[j] * 1.0
            if pj <= 0.0:
                continue
            dot = 0.0
            for a in range(d):
                dot += normal_all[j, a] * n[a]
            if dot < 0.0:
                continue
            r2, xi1, xi2, eta = tangent_coords(pos, i, j, n, t1, t2, d)
            if r2 >= h * h:
                continue
            # in units of h: keeps the normal equations well scaled
            xi1 /= h
            xi2 /= h
            eta /= h
            w = (1.0 - math.sqrt(r2) / h) ** 2 * pj
            if d == 2:
                v = 1.0
                for k in range(nb_):
                    phi[k] = v
                    v *= xi1
            else:
                quadric_basis(phi, xi1, xi2)
            q4 = (xi1 * xi1 + xi2 * xi2) ** 2
            for r in range(nb_):
                rhs[r] += w * phi[r] * eta
                m4[r] += w * phi[r] * q4
                for c in range(nb_):
                    A[r, c] += w * phi[r] * phi[c]
            count += 1
        if count < nb_ + 1:
            continue
        if not _solve_into(A, rhs, work_m, work_v, x):
            continue
        out[i] = fitted_graph(x, n, t1, t2, h, kmax, nfit[i])
        offset[i] = x[0] * h
        if degree == 2 or d == 3:
            if _solve_into(A, m4, work_m, work_v, g):
                quartic[i] = g[2] if d == 2 else g[3] + g[5]


@nb.njit(cache=True)
def height_fit_correction(pos, ptr, idx, normal_all, surf, pts, radius, kappa_all, quartic, second, kmax, out):
    """The curvature of the owned ``surf`` particles with the quadratic fit's truncation bias removed (1/m).

    A plane curve in its normal frame at a point (arc length ~ xi) is
    eta = -kappa xi^2/2 - kappa' xi^3/6 - (kappa'' + 3 kappa^3) xi^4/24 + ...
    (the Taylor series of the graph of a curve of curvature kappa(s)); the
    quadratic fit reads the quartic term into its xi^2 coefficient by
    g = ``quartic`` (xi in units of h), so (all in units of h)

        kappa_fit = kappa + g (kappa'' + 3 kappa^3) / 12.

    The kappa^3 part is the bias on a circle; kappa'' is the attenuation of
    a varying curvature (a mode's gain falls as (n h/R)^2 without it). With
    ``second`` (2D) kappa'' comes from a weighted quadratic fit of the
    fitted kappa_j of the surface points within h against xi; without it only
    the circle's part is removed. 3D: the sphere (total curvature k = 2/R,
    eta = -k |xi|^2/4 - k^3 |xi|^4/64) gives kappa_fit = k + g k^3/32, g the
    sum of the two xi^2 rows; with ``second`` also the surface Laplacian of
    the curvature, the 3D counterpart of kappa'' (its quartic term in the
    graph, of the other sign to the cubic's for a mode):

        kappa_fit = k + g (k^3 + lap_s k) / 32          (units of h)

    (the coefficient 1/32 of lap_s k read off the fit of the exact surface
    r = R (1 + eps P_2) at h/R = 0.48-0.68, docs/journal/3d.md sessions s20
    and s21; lap_s k from ``surface_laplacian_3d``). kappa is solved from kappa_fit by fixed-point
    steps (a contraction while 3 c k^2 < 1/2, c the cubic coefficient, k in
    units of 1/h; else the fitted value is kept). ``kappa_all`` and the
    point weights ``pts`` (as in ``height_fit_curvature``) cover the halo.
    """
    d = pos.shape[1]
    A = np.zeros((3, 3))
    rhs = np.zeros(3)
    phi = np.zeros(3)
    for i in range(len(ptr) - 1):
        out[i] = kappa_all[i] if surf[i] else 0.0
        g = quartic[i]
        if not surf[i] or g == 0.0:
            continue
        n = normal_all[i]
        h = radius[i]
        lin = 0.0       # g kappa''/12, units of 1/h
        if second and d == 2:
            A[:, :] = 0.0
            rhs[:] = 0.0
            count = 0
            for q in range(ptr[i] - 1, ptr[i + 1]):
                j = i if q == ptr[i] - 1 else idx[q]
                pj = pts[j] * 1.0
                if pj <= 0.0:
                    continue
                dot = normal_all[j, 0] * n[0] + normal_all[j, 1] * n[1]
                dx = pos[j, 0] - pos[i, 0]
                dy = pos[j, 1] - pos[i, 1]
                r2 = dx * dx + dy * dy
                if dot < 0.0 or r2 >= h * h:
                    continue
                xi = (-dx * n[1] + dy * n[0]) / h
                w = (1.0 - math.sqrt(r2) / h) ** 2 * pj
                phi[0] = 1.0
                phi[1] = xi
                phi[2] = xi * xi
                for r in range(3):
                    rhs[r] += w * phi[r] * kappa_all[j] * h
                    for c in range(3):
                        A[r, c] += w * phi[r] * phi[c]
                count += 1
            if count < 4:
                continue
            x, ok = _solve(A, rhs)
            if not ok:
                continue
            lin = g * 2.0 * x[2] / 12.0
        elif second:
            lap, ok = surface_laplacian_3d(pos, ptr, idx, normal_all, pts, kappa_all, i, h)
            if not ok:
                continue
            lin = g * lap / 32.0
        fitted = kappa_all[i] * h
        cub = 3.0 * g / 12.0 if d == 2 else g / 32.0
        if 3.0 * abs(cub) * fitted * fitted >= 0.5:
            continue
        k = fitted
        for _ in range(6):
            k = fitted - lin - cub * k * k * k
        out[i] = min(max(k / h, -kmax), kmax)


@nb.njit(cache=True)
def surface_laplacian_3d(pos, ptr, idx, normal_all, pts, kappa_all, i, h):
    """h^3 lap_s kappa at particle i (3D, dimensionless; kappa_all in 1/m, h in m) and whether the fit held.

    The fitted curvatures h kappa_j of the surface points j within h (point
    weight pts_j > 0, n_j . n_i >= 0, weight (1 - r_ij/h)^2 p_j, as the height
    fit's) are fitted by least squares with the quadric a + b.xi + xi^T C xi
    over the tangent plane of i (xi in units of h); on a surface of small
    slope lap_s kappa = 2 tr C. Fewer than 7 points or a singular system: no fit.
    """
    n = normal_all[i]
    t1, t2 = tangent_frame(n, 3)
    A = np.zeros((6, 6))
    rhs = np.zeros(6)
    phi = np.zeros(6)
    count = 0
    for q in range(ptr[i] - 1, ptr[i + 1]):
        j = i if q == ptr[i] - 1 else idx[q]
        pj = pts[j] * 1.0
        if pj <= 0.0:
            continue
        dot = 0.0
        for a in range(3):
            dot += normal_all[j, a] * n[a]
        r2, xi1, xi2, _ = tangent_coords(pos, i, j, n, t1, t2, 3)
        if dot < 0.0 or r2 >= h * h:
            continue
        xi1 /= h
        xi2 /= h
        w = (1.0 - math.sqrt(r2) / h) ** 2 * pj
        quadric_basis(phi, xi1, xi2)
        for r in range(6):
            rhs[r] += w * phi[r] * kappa_all[j] * h
            for c in range(6):
                A[r, c] += w * phi[r] * phi[c]
        count += 1
    if count < 7:
        return 0.0, False
    x, ok = _solve(A, rhs)
    if not ok:
        return 0.0, False
    return 2.0 * (x[3] + x[5]), True
