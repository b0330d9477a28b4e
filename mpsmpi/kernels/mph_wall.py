"""Kernels of the MPH pressure's smooth wall (``[pressure] wall = "smooth"``, ``mpsmpi.pressure_mph``).

Why (measured, docs/journal/attraction.md section 13): with the wall's
particles in the pressure number density, a fluid layer sliding along a wall
lattice of the same spacing l0 changes its compression energy periodically
(the wall particles' own psi, compressed under the wetting layer, and the
wall's share in the fluid's psi): a static barrier that holds the contact
line. Here the wall enters the fluid's density by its mean over the
tangential position, as a function of the distance to the wall's layer only.

A solid particle j on a flat wall face with unit normal n_j along a lattice
axis a (n_j = s e_a, s = +-1, pointing into the fluid) adds to the pressure
number density of a fluid particle i

    W_ij = omega(delta) prod_{b != a} B(t_b / l0),   delta = s (x_i - x_j)_a,  t_b = (x_i - x_j)_b     (1)

with B the cubic B-spline (B(u) = 2/3 - u^2 + |u|^3/2 for |u| < 1, (2 - |u|)^3/6 for 1 <= |u| < 2):
its integer translates sum to 1, so one wall layer of spacing l0 adds
omega(delta) wherever i stands along it, and omega is the lattice-averaged
sum of the MPH kernel w_p(r) = (1 - r/h)^2 over that layer, per particle of
it (area l0^(d-1)):

    omega(delta) = l0^-(d-1) int w_p(sqrt(|t|^2 + delta^2)) d^(d-1) t                                 (2)

In 2D, with T = sqrt(h^2 - delta^2) (|delta| < h),

    omega = (2/l0) [ T - (T h + delta^2 ln((T + h)/|delta|))/h + (delta^2 T + T^3/3)/h^2 ],
    omega' = -(4 delta/(h l0)) [ ln((T + h)/|delta|) - T/h ];

in 3D (polar coordinates in the layer, u = |delta|/h)

    omega = (2 pi h^2/l0^2) [ 1/12 - u^2/2 + 2u^3/3 - u^4/4 ],   omega' = -(2 pi/l0^2) delta (1 - u)^2.

(Derivation: (1 - r/h)^2 = 1 - 2r/h + r^2/h^2 integrated over t at fixed
delta, int r dt = (t r + delta^2 ln(t + r))/2; in 3D int_delta^h w_p(r) r dr.)
The gradient of (1) with respect to x_i (1/m): along a, s omega' prod B; along
b, omega B'(t_b/l0)/l0 prod_{c != a, b} B. Its tangential part sums to zero
over a layer, so the wall pushes along its normal only, on average.

Solid particles whose normal is not a lattice axis (a corner's bisector) are
not smoothed: the caller gives them axis -1 and they keep the particle
kernel w_p(r_ij). Units: positions m, h and l0 m, W and omega dimensionless,
gradients 1/m.
"""
import math

import numba as nb
import numpy as np

from . import FLUID


def wall_axes(kind, normal):
    """(axis, sign) per particle: the lattice axis a and the sign s of a solid particle's unit normal
    n = s e_a, axis -1 for fluid particles and for normals that are not a lattice axis (corners)."""
    absn = np.abs(normal)
    axis = np.argmax(absn, axis=1).astype(np.int64)
    rows = np.arange(len(kind))
    along = (kind != FLUID) & np.isclose(absn[rows, axis], 1.0) & (absn.sum(axis=1) < 1.0 + 1e-9)
    sign = np.where(normal[rows, axis] < 0.0, -1.0, 1.0)
    return np.where(along, axis, -1), sign


@nb.njit(cache=True, inline="always")
def _spline(u):
    """(B(u), B'(u)): the cubic B-spline of support |u| < 2 and its derivative."""
    a = abs(u)
    sg = 1.0 if u >= 0.0 else -1.0
    if a < 1.0:
        return 2.0 / 3.0 - a * a + 0.5 * a * a * a, sg * (-2.0 * a + 1.5 * a * a)
    if a < 2.0:
        b = 2.0 - a
        return b * b * b / 6.0, -sg * 0.5 * b * b
    return 0.0, 0.0


@nb.njit(cache=True, inline="always")
def layer_weight(delta, h, l0, d):
    """(omega(delta), omega'(delta)) of eq. (2): the mean share of one wall layer at distance delta
    (m) in the MPH pressure number density, per particle of the layer (dimensionless, 1/m)."""
    a = abs(delta)
    if a >= h:
        return 0.0, 0.0
    if d == 3:
        u = a / h
        w = 2.0 * math.pi * h * h / (l0 * l0) * (1.0 / 12.0 - u * u / 2.0 + 2.0 * u ** 3 / 3.0 - u ** 4 / 4.0)
        return w, -2.0 * math.pi / (l0 * l0) * delta * (1.0 - u) ** 2
    T = math.sqrt(h * h - a * a)
    lg = math.log((T + h) / a) if a > 0.0 else 0.0
    w = 2.0 / l0 * (T - (T * h + a * a * lg) / h + (a * a * T + T ** 3 / 3.0) / (h * h))
    return w, -4.0 * delta / (h * l0) * (lg - T / h)


@nb.njit(cache=True)
def fluid_list(ptr, idx, kind, rows):
    """The list of ``rows`` (local indices) restricted to fluid neighbours, as (ptr, idx) over every
    particle of the list (the other rows empty)."""
    n = len(ptr) - 1
    keep = np.zeros(n, np.bool_)
    for k in range(len(rows)):
        keep[rows[k]] = True
    ptr_f = np.zeros(n + 1, ptr.dtype)
    for i in range(n):
        c = 0
        if keep[i]:
            for q in range(ptr[i], ptr[i + 1]):
                if kind[idx[q]] == FLUID:
                    c += 1
        ptr_f[i + 1] = ptr_f[i] + c
    idx_f = np.empty(ptr_f[n], idx.dtype)
    for i in range(n):
        if keep[i]:
            c = ptr_f[i]
            for q in range(ptr[i], ptr[i + 1]):
                if kind[idx[q]] == FLUID:
                    idx_f[c] = idx[q]
                    c += 1
    return ptr_f, idx_f


@nb.njit(cache=True)
def wall_terms(pos, vel, kind, axis, sign, ptr, idx, h, l0, rows, dens, grad, rate):
    """For each fluid row k (particle i = rows[k]) the solid neighbours' share: dens[k] = sum_j W_ij
    (eq. (1); axis -1: w_p(r_ij)), grad[k] = sum_j grad_i W_ij (1/m) and rate[k] = sum_j
    grad_i W_ij . (u_i - u_j) (1/s), the wall's part of d n_i/dt."""
    d = pos.shape[1]
    g = np.zeros(3)          # scratch, allocated once (an allocation per pair costs more than the pair)
    gj = np.zeros(3)
    bs = np.zeros(3)
    dbs = np.zeros(3)
    for k in range(len(rows)):
        i = rows[k]
        s_n = 0.0
        g[:] = 0.0
        r_s = 0.0
        for q in range(ptr[i], ptr[i + 1]):
            j = idx[q]
            if kind[j] == FLUID:
                continue
            gj[:] = 0.0
            a = axis[j]
            if a < 0:
                r2 = 0.0
                for b in range(d):
                    r2 += (pos[i, b] - pos[j, b]) ** 2
                if r2 >= h * h or r2 == 0.0:
                    continue
                r = math.sqrt(r2)
                t = 1.0 - r / h
                s_n += t * t
                for b in range(d):
                    gj[b] = -2.0 * t / h * (pos[i, b] - pos[j, b]) / r
            else:
                delta = sign[j] * (pos[i, a] - pos[j, a])
                om, dom = layer_weight(delta, h, l0, d)
                if om == 0.0:
                    continue
                phi = 1.0
                for b in range(d):
                    if b == a:
                        continue
                    bs[b], dbs[b] = _spline((pos[i, b] - pos[j, b]) / l0)
                    phi *= bs[b]
                if phi == 0.0:
                    continue
                s_n += om * phi
                gj[a] = sign[j] * dom * phi
                for b in range(d):
                    if b == a:
                        continue
                    other = 1.0
                    for c in range(d):
                        if c != a and c != b:
                            other *= bs[c]
                    gj[b] = om * dbs[b] / l0 * other
            for b in range(d):
                g[b] += gj[b]
                r_s += gj[b] * (vel[i, b] - vel[j, b])
        dens[k] = s_n
        for b in range(d):
            grad[k, b] = g[b]
        rate[k] = r_s


@nb.njit(cache=True)
def add_own_columns(indptr, cols, vals, col_base, rows, add):
    """vals[row k, column col_base[rows[k]] + a] += add[k, a]: the wall's term of a fluid row's own
    velocity columns (present in every fluid row of ``kernels.mph.rate_rows``)."""
    d = add.shape[1]
    for k in range(len(rows)):
        c0 = col_base[rows[k]]
        for q in range(indptr[k], indptr[k + 1]):
            a = cols[q] - c0
            if 0 <= a < d:
                vals[q] += add[k, a]
