"""Kernels of the one-sided attraction (surface tension from a number-density deficit).

The model (``mpsmpi.effects.attraction`` states it whole; after the MPH method of
Kondo & Matsumoto, CMAME 385 (2021) 114072, in our own normalisation) is one
potential energy of the particle positions,

    E = (A/2) sum_i [ D_i^2 + K^2 |g_i|^2 ],   D_i = max(0, 1 - n_i),       (1)

    n_i = sum_j c_ij w_a(r_ij),      w_a(r) = f_a(r/h) / N_a,  f_a(s) = s^2 (1 - s)^4,
    g_i = sum_j c_ij x_ij w_g(r_ij), w_g(r) = f_g(r/h) / M_g,  f_g(s) = (1 - s)^4,

with x_ij = x_j - x_i, r_ij = |x_ij| < h, N_a = sum_lattice f_a (so n = 1 inside a
perfect lattice) and M_g = sum_lattice (|x|^2 / d) f_g / l0 (so g = l0 grad(n)/n
for a linear density ramp: g is dimensionless). c_ij = 1 between particles of the
same class (liquid-liquid, solid-solid) and c_w (the wetting weight) between a
liquid and a solid particle; c_ij = c_ji. A = a l0^(d-1) (J/m in 2D, J in 3D).

Forces are F_i = -dE/dx_i exactly. With dn_k/dx_i = -sum_j c_ij w_a'(r_ij) e_ij
(k = i) or -c_ij w_a'(r_ij) e_ij (k = j), e_ij = x_ij / r_ij, and with
J(x) = d(x w_g(|x|))/dx = w_g I + w_g'(r) x x^T / r (symmetric, even in x):

    F_i = -A sum_j c_ij [ w_a'(r_ij) (D_i + D_j) e_ij + K^2 J(x_ij) (g_j - g_i) ].   (2)

(dE/dx_i = A sum_k [D_k dD_k/dx_i + K^2 (dg_k/dx_i)^T g_k], dD_k = -dn_k where D_k > 0;
the term of k = i gives the D_i and the -g_i parts, k = j the D_j and g_j parts.)
w_a' > 0 for s < 1/3 (f_a' = 2 s (1 - s)^3 (1 - 3 s)): a pair closer than h/3
is pushed apart by the deficit term, so the attraction cannot collapse
surface particles into pairs where the free-surface pressure (P = 0) holds
nothing against it. Why these shapes (smooth at s = 0, C^3 at s = 1): the
lattice sums of a kernel with a kink at the cut-off change erratically under
strain (shells crossing h); docs/journal/attraction.md compares them.

Each pair term changes sign under i <-> j (e_ji = -e_ij, J even), so the pair
forces cancel pair by pair: the total momentum is conserved exactly.

Units: positions m, h m, n and g dimensionless, D dimensionless; the returned
force sums are per unit A (1/m): multiply by A.
"""
import math

import numba as nb
import numpy as np

from . import FLUID
from .operators import coordinates, offset_from, store_row


@nb.njit(cache=True, inline="always")
def _weight(fluid_i, kind_j, cross):
    """c_ij: 1 within a class (liquid-liquid, solid-solid), ``cross`` across it (``fluid_i``: i is liquid)."""
    if fluid_i == (kind_j == FLUID):
        return 1.0
    return cross


@nb.njit(cache=True, inline="always")
def _fields_d(pos, kind, ptr, idx, h, norm_a, norm_g, cross, sel, n_out, g_out, d):
    h2 = h * h
    inv_h = 1.0 / h          # products, not quotients, in the pair loop (a division costs ~5 products)
    for i in range(len(ptr) - 1):
        if not sel[i]:
            n_out[i] = 0.0
            store_row(g_out, i, 0.0, 0.0, 0.0)
            continue
        xi, yi, zi = coordinates(pos, i, d)
        fi = kind[i] == FLUID
        sn = gx = gy = gz = 0.0
        for q in range(ptr[i], ptr[i + 1]):
            j = idx[q]
            dx, dy, dz, r2 = offset_from(pos, j, xi, yi, zi, d)
            if r2 >= h2:
                continue
            s = math.sqrt(r2) * inv_h
            t2 = (1.0 - s) * (1.0 - s)
            c = _weight(fi, kind[j], cross) * t2 * t2
            sn += c * s * s
            gx += c * dx
            gy += c * dy
            gz += c * dz
        n_out[i] = sn / norm_a
        store_row(g_out, i, gx / norm_g, gy / norm_g, gz / norm_g)


@nb.njit(cache=True)
def attraction_fields(pos, kind, ptr, idx, h, norm_a, norm_g, cross, sel, n_out, g_out):
    """One pass over the list: n_i = sum_j c_ij f_a(r_ij/h) / norm_a (dimensionless) and
    g_i = sum_j c_ij x_ij f_g(r_ij/h) / norm_g (dimensionless; norm_g in m) for the owned
    particles with ``sel`` (0 for the others); f_a(s) = s^2 (1 - s)^4, f_g(s) = (1 - s)^4.
    (The body ``_fields_d`` takes the dimension as a literal, its sums in local scalars:
    ``operators.pair_offset`` says why.)"""
    d = pos.shape[1]
    if d == 2:
        _fields_d(pos, kind, ptr, idx, h, norm_a, norm_g, cross, sel, n_out, g_out, 2)
    elif d == 3:
        _fields_d(pos, kind, ptr, idx, h, norm_a, norm_g, cross, sel, n_out, g_out, 3)
    else:
        _fields_d(pos, kind, ptr, idx, h, norm_a, norm_g, cross, sel, n_out, g_out, d)


@nb.njit(cache=True, inline="always")
def _force_d(pos, kind, ptr, idx, h, norm_a, norm_g, cross, k2, deficit, grad, sel, out, d):
    h2 = h * h
    # the constants of eq. (2) as factors (products, not quotients, in the pair loop):
    # -w_a' = ca s t^3 (1 - 3 s), ca = -2 / (h norm_a); w_g = t^4 / norm_g; w_g' r = -4 s t^3 / norm_g
    inv_h = 1.0 / h
    ca = -2.0 / (h * norm_a)
    kg = k2 / norm_g
    for i in range(len(ptr) - 1):
        if not sel[i]:
            store_row(out, i, 0.0, 0.0, 0.0)
            continue
        xi, yi, zi = coordinates(pos, i, d)
        fi = kind[i] == FLUID
        di = deficit[i]
        gxi = grad[i, 0]
        gyi = grad[i, 1] if d > 1 else 0.0
        gzi = grad[i, 2] if d > 2 else 0.0
        fx = fy = fz = 0.0
        for q in range(ptr[i], ptr[i + 1]):
            j = idx[q]
            ex, ey, ez, r2 = offset_from(pos, j, xi, yi, zi, d)
            if r2 >= h2 or r2 == 0.0:
                continue
            r = math.sqrt(r2)
            inv_r = 1.0 / r
            s = r * inv_h
            c = _weight(fi, kind[j], cross)
            ex *= inv_r
            ey *= inv_r
            ez *= inv_r
            t = 1.0 - s
            t3 = t * t * t
            # the deficit term: -w_a' (D_i + D_j) e_ij
            fa = c * ca * s * t3 * (1.0 - 3.0 * s) * (di + deficit[j])
            # the square-gradient term: -K^2 J (g_j - g_i) = -K^2 [w_g dg + (w_g' r) e (e . dg)]
            ck = c * kg
            wg = ck * t3 * t
            wgr = -4.0 * ck * s * t3
            dgx = grad[j, 0] - gxi
            edg = ex * dgx
            dgy = dgz = 0.0
            if d > 1:
                dgy = grad[j, 1] - gyi
                edg += ey * dgy
            if d > 2:
                dgz = grad[j, 2] - gzi
                edg += ez * dgz
            b = fa - wgr * edg
            fx += b * ex - wg * dgx
            fy += b * ey - wg * dgy
            fz += b * ez - wg * dgz
        store_row(out, i, fx, fy, fz)


@nb.njit(cache=True)
def attraction_force(pos, kind, ptr, idx, h, norm_a, norm_g, cross, k2, deficit, grad, sel, out):
    """Eq. (2) per unit A (1/m) for the owned particles with ``sel``: ``deficit``
    (D, local = owned + halo) and ``grad`` (g, local) of every particle within h.

    w_a'(r) = f_a'(s) / (h norm_a), f_a'(s) = 2 s (1 - s)^3 (1 - 3 s);
    J = w_g I + w_g'(r) r e e^T, w_g = (1 - s)^4 / norm_g, w_g' r = -4 s (1 - s)^3 / norm_g.
    (The body ``_force_d`` as ``_fields_d``.)
    """
    d = pos.shape[1]
    if d == 2:
        _force_d(pos, kind, ptr, idx, h, norm_a, norm_g, cross, k2, deficit, grad, sel, out, 2)
    elif d == 3:
        _force_d(pos, kind, ptr, idx, h, norm_a, norm_g, cross, k2, deficit, grad, sel, out, 3)
    else:
        _force_d(pos, kind, ptr, idx, h, norm_a, norm_g, cross, k2, deficit, grad, sel, out, d)


def deficit_of(n):
    """D = max(0, 1 - n): the one-sided deficit (0 in the bulk, where n >= 1)."""
    return np.maximum(1.0 - n, 0.0)


def energy_terms(deficit, grad, k2):
    """Per-particle (D_i^2 + K^2 |g_i|^2) / 2 (dimensionless; times A = a l0^(d-1) for J/m or J)."""
    return 0.5 * (deficit * deficit + k2 * (grad * grad).sum(axis=1))


@nb.njit(cache=True, inline="always")
def _core_d(pos, ptr, idx, rc, sel, out, energy, d):
    rc2 = rc * rc
    for i in range(len(ptr) - 1):
        energy[i] = 0.0
        if not sel[i]:
            store_row(out, i, 0.0, 0.0, 0.0)
            continue
        xi, yi, zi = coordinates(pos, i, d)
        fx = fy = fz = e = 0.0
        for q in range(ptr[i], ptr[i + 1]):
            j = idx[q]
            dx, dy, dz, r2 = offset_from(pos, j, xi, yi, zi, d)
            if r2 >= rc2 or r2 == 0.0:
                continue
            r = math.sqrt(r2)
            t = 1.0 - r / rc
            e += 0.25 * t * t
            c = t / (rc * r)
            fx -= c * dx
            fy -= c * dy
            fz -= c * dz
        energy[i] = e
        store_row(out, i, fx, fy, fz)


@nb.njit(cache=True)
def core_force(pos, ptr, idx, rc, sel, out, energy):
    """Soft core, per unit of its coefficient A_c: the pair energy (A_c/2)(1 - r/rc)^2 for
    r < rc, zero beyond (so a lattice of spacing l0 > rc feels nothing).

    out_i = -dE/dx_i = sum_j (1 - r_ij/rc)/rc (-e_ij) (1/m): repulsive, antisymmetric pair
    by pair; energy_i = sum_j (1 - r_ij/rc)^2 / 4 (half of each pair). Owned rows with ``sel``.
    (The body ``_core_d`` as ``_fields_d``.)
    """
    d = pos.shape[1]
    if d == 2:
        _core_d(pos, ptr, idx, rc, sel, out, energy, 2)
    elif d == 3:
        _core_d(pos, ptr, idx, rc, sel, out, energy, 3)
    else:
        _core_d(pos, ptr, idx, rc, sel, out, energy, d)


# ---------------------------------------------------------------------------- the difference form of the gradient
# (``surface_tension.gradient = "difference"``, ``effects.attraction.DifferenceAttraction``)
#
#     E = (A/2) sum_i [ D_i^2 + K^2 G_i ],   G_i = sum_j c_ij f_g(r_ij/h) (D_j - D_i)^2 / M_g        (3)
#
# M_g = sum_lattice (|x|^2/d) f_g (x in l0, ``lattice_sums.gradient_norm``), so that for a ramp D = k.x
# G = |l0 k|^2: the square gradient of the deficit, as |g|^2 is that of n. G vanishes wherever D is
# uniform whatever the arrangement (D = 0 in the bulk), where the moment g_i = sum_j x_ij w_g does not
# (it reads a non-centrosymmetric neighbourhood). With Phi_k = dE/dD_k / A = D_k + 2 K^2 L_k,
# L_k = sum_j c_kj f_g (D_k - D_j) / M_g, and dD_k/dn_k = -[D_k > 0]:
#
#     F_i = -A sum_j c_ij [ w_a'(r_ij) (Phi_i^+ + Phi_j^+) - (K^2/M_g) (f_g'(s)/h) (D_j - D_i)^2 ] e_ij      (4)
#
# Phi^+ = Phi [D > 0]; the first part is eq. (2)'s deficit term with Phi^+ for D, the second the
# pair's own weight (f_g' = -4 (1 - s)^3 < 0: a pair across a deficit step is pushed apart). Both
# parts are odd under i <-> j: momentum is conserved pair by pair.


@nb.njit(cache=True, inline="always")
def _difference_fields_d(pos, kind, ptr, idx, h, norm_m, cross, deficit, sel, G_out, L_out, d):
    h2 = h * h
    for i in range(len(ptr) - 1):
        G_out[i] = 0.0
        L_out[i] = 0.0
        if not sel[i]:
            continue
        xi, yi, zi = coordinates(pos, i, d)
        fi = kind[i] == FLUID
        di = deficit[i]
        sg = sl = 0.0
        for q in range(ptr[i], ptr[i + 1]):
            j = idx[q]
            r2 = offset_from(pos, j, xi, yi, zi, d)[3]
            if r2 >= h2 or r2 == 0.0:
                continue
            t = 1.0 - math.sqrt(r2) / h
            c = _weight(fi, kind[j], cross) * t * t * t * t
            dd = di - deficit[j]
            sg += c * dd * dd
            sl += c * dd
        G_out[i] = sg / norm_m
        L_out[i] = sl / norm_m


@nb.njit(cache=True)
def difference_fields(pos, kind, ptr, idx, h, norm_m, cross, deficit, sel, G_out, L_out):
    """G_i and L_i of eq. (3) (dimensionless) for the owned particles with ``sel``; ``deficit`` local
    (owned + halo), ``norm_m`` = M_g (dimensionless). (The body as ``_fields_d``.)"""
    d = pos.shape[1]
    if d == 2:
        _difference_fields_d(pos, kind, ptr, idx, h, norm_m, cross, deficit, sel, G_out, L_out, 2)
    elif d == 3:
        _difference_fields_d(pos, kind, ptr, idx, h, norm_m, cross, deficit, sel, G_out, L_out, 3)
    else:
        _difference_fields_d(pos, kind, ptr, idx, h, norm_m, cross, deficit, sel, G_out, L_out, d)


@nb.njit(cache=True, inline="always")
def _difference_force_d(pos, kind, ptr, idx, h, norm_a, norm_m, cross, k2, deficit, phi, sel, out, d):
    h2 = h * h
    for i in range(len(ptr) - 1):
        if not sel[i]:
            store_row(out, i, 0.0, 0.0, 0.0)
            continue
        xi, yi, zi = coordinates(pos, i, d)
        fi = kind[i] == FLUID
        di = deficit[i]
        pi = phi[i]
        fx = fy = fz = 0.0
        for q in range(ptr[i], ptr[i + 1]):
            j = idx[q]
            ex, ey, ez, r2 = offset_from(pos, j, xi, yi, zi, d)
            if r2 >= h2 or r2 == 0.0:
                continue
            r = math.sqrt(r2)
            s = r / h
            c = _weight(fi, kind[j], cross)
            t = 1.0 - s
            dd = deficit[j] - di
            f = (-2.0 * s * t * t * t * (1.0 - 3.0 * s) / (h * norm_a) * (pi + phi[j])
                 - k2 / norm_m * 4.0 * t * t * t / h * dd * dd)
            fx += c * f * ex / r
            fy += c * f * ey / r
            fz += c * f * ez / r
        store_row(out, i, fx, fy, fz)


@nb.njit(cache=True)
def difference_force(pos, kind, ptr, idx, h, norm_a, norm_m, cross, k2, deficit, phi, sel, out):
    """Eq. (4) per unit A (1/m) for the owned particles with ``sel``; ``deficit`` (D) and ``phi``
    (Phi^+) local (owned + halo). (The body as ``_fields_d``.)"""
    d = pos.shape[1]
    if d == 2:
        _difference_force_d(pos, kind, ptr, idx, h, norm_a, norm_m, cross, k2, deficit, phi, sel, out, 2)
    elif d == 3:
        _difference_force_d(pos, kind, ptr, idx, h, norm_a, norm_m, cross, k2, deficit, phi, sel, out, 3)
    else:
        _difference_force_d(pos, kind, ptr, idx, h, norm_a, norm_m, cross, k2, deficit, phi, sel, out, d)


def difference_potential(deficit, L, k2):
    """Phi^+ = (D + 2 K^2 L) [D > 0] (dimensionless): dE/dD per A where D can change."""
    return np.where(deficit > 0.0, deficit + 2.0 * k2 * L, 0.0)
