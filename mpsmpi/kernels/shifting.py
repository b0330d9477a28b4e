"""Particle-shifting kernels (Lind et al. 2012; Skillen et al. 2013; Khayyer,
Gotoh & Shimizu 2017), in the MPS form of docs/journal/stability.md.

Concentration gradient: the MPS gradient (SPEC.md) of the uniform
concentration C = 1 in its symmetric (sum) form, C_i + C_j = 2,

    <grad C>_i = 2d/n0 sum_j r_ij/|r_ij|^2 w(|r_ij|)          (1/m)

zero for an interior particle of a perfect lattice, pointing towards the side
where the neighbours crowd (and inwards at a free surface). The shift moves a
particle down that gradient (Fick's law, Lind et al. 2012) with a diffusion
coefficient of Skillen et al.'s form D_i = A l0 U_i dt:

    dr_i = -A l0 U_i dt <grad C>_i                             (m)

where U_i is |u_i| (Skillen et al. 2013: "absolute") or, by default, the
local velocity spread U_i = max_j |u_j - u_i| over the fluid neighbours
within re ("local"): the same for a drop at rest and one translating at
constant velocity (Galilean invariant), largest where the velocity is noisy.

At a free surface only the tangential part is kept (Lind et al. 2012; the
normal part would pull surface particles outwards and inflate the body):
dr_i <- (I - n_i n_i) dr_i with the outward unit normal n_i. Every shift is
capped at ``max_shift`` (m).
"""
import math

import numba as nb
import numpy as np

from .operators import clear_row, coordinates, offset_from, store_row, weight, weight_cutoff2


@nb.njit(cache=True, inline="always")
def _concentration_gradient(pos, kind, ptr, idx, re, coef, mask, sel, out, d):
    cut2 = weight_cutoff2(re)
    for i in range(len(ptr) - 1):
        if not clear_row(out, i, sel):
            continue
        x, y, z = coordinates(pos, i, d)
        # the sums start from 0, as out_i did (0 + t is t): the same bits as adding into out
        g0 = g1 = g2 = 0.0
        for p in range(ptr[i], ptr[i + 1]):
            j = idx[p]
            if not mask[kind[j]]:
                continue
            dx, dy, dz, r2 = offset_from(pos, j, x, y, z, d)
            if r2 >= cut2:
                continue         # w = 0 for certain
            w = weight(np.sqrt(r2), re)
            if w == 0.0:
                continue
            f = coef * w / r2
            g0 += f * dx
            g1 += f * dy
            g2 += f * dz
        store_row(out, i, g0, g1, g2)


@nb.njit(cache=True)
def concentration_gradient(pos, kind, ptr, idx, re, coef, mask, sel, out):
    """out_i = coef * sum_j r_ij/|r_ij|^2 w(|r_ij|) over masked neighbours within re
    (coef = 2d/n0 gives <grad C>_i, 1/m); 0 where ``sel`` is false.

    The sums are local scalars and the dimension a literal (as in kernels/operators.py):
    the former per-pair stores into ``out`` ran this 3-4x slower in 3D (session s23-perf3)."""
    d = pos.shape[1]
    if d == 2:
        _concentration_gradient(pos, kind, ptr, idx, re, coef, mask, sel, out, 2)
    elif d == 3:
        _concentration_gradient(pos, kind, ptr, idx, re, coef, mask, sel, out, 3)
    else:
        _concentration_gradient(pos, kind, ptr, idx, re, coef, mask, sel, out, d)


@nb.njit(cache=True, inline="always")
def _velocity_spread(pos, vel, kind, ptr, idx, re, mask, sel, out, d):
    r2max = re * re
    for i in range(len(ptr) - 1):
        out[i] = 0.0
        if not sel[i]:
            continue
        x, y, z = coordinates(pos, i, d)
        u, v, w = coordinates(vel, i, d)
        best = 0.0
        for p in range(ptr[i], ptr[i + 1]):
            j = idx[p]
            if not mask[kind[j]] or offset_from(pos, j, x, y, z, d)[3] >= r2max:
                continue
            s = offset_from(vel, j, u, v, w, d)[3]
            best = max(best, s)
        out[i] = math.sqrt(best)


@nb.njit(cache=True)
def velocity_spread(pos, vel, kind, ptr, idx, re, mask, sel, out):
    """out_i = max_j |u_j - u_i| over masked neighbours within re (m/s); 0 where unselected."""
    d = pos.shape[1]
    if d == 2:
        _velocity_spread(pos, vel, kind, ptr, idx, re, mask, sel, out, 2)
    elif d == 3:
        _velocity_spread(pos, vel, kind, ptr, idx, re, mask, sel, out, 3)
    else:
        _velocity_spread(pos, vel, kind, ptr, idx, re, mask, sel, out, d)


@nb.njit(cache=True)
def shift_vectors(grad_c, speed, dt, scale, tangential, normal, max_shift, sel, out):
    """out_i = -scale speed_i dt grad_c_i (scale = A l0, m; speed_i = U_i, m/s), its normal part
    removed where ``tangential`` (outward unit ``normal``), capped at ``max_shift``
    (m); 0 where ``sel`` is false. Returns the largest |shift| before the cap (m)."""
    d = grad_c.shape[1]
    largest = 0.0
    for i in range(grad_c.shape[0]):
        if not clear_row(out, i, sel):
            continue
        coef = -scale * speed[i] * dt
        for a in range(d):
            out[i, a] = coef * grad_c[i, a]
        if tangential[i]:
            dot = 0.0
            for a in range(d):
                dot += out[i, a] * normal[i, a]
            for a in range(d):
                out[i, a] -= dot * normal[i, a]
        s = 0.0
        for a in range(d):
            s += out[i, a] * out[i, a]
        s = math.sqrt(s)
        largest = max(largest, s)
        if s > max_shift:
            for a in range(d):
                out[i, a] *= max_shift / s
    return largest
