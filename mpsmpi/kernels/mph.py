"""Kernels of the MPH pressure (``[pressure] model = "mph"``, ``mpsmpi.pressure_mph``).

The pressure number density and its rate, with the kernel of Kondo's MPH
(w_p(r) = (1 - r/h)^2 for r < h, 0 beyond; dimensionless), normalised so
that psi is the volumetric compression of the lattice (``pressure_mph``
derives the norms):

    psi_i   = (n_i - n0_p) / N_p,          n_i = sum_{j != i} w_p(r_ij)          (1)
    (B u)_i = sum_{j != i} w_p'(r_ij) e_ij . (u_j - u_i) / N_p  = d psi_i / dt  (2)

with e_ij = (x_j - x_i)/r_ij, w_p'(r) = -2 (1 - r/h)/h (1/m). Every kind of
neighbour counts in n_i (fluid, wall and dummy, as in the MPS number
density); only fluid velocities are unknowns of the pressure system, the
others enter (2) with their own (fixed) velocity.

B as a sparse matrix (``rate_rows``): row i (a pressure particle: fluid or
wall), column (j, a) = fluid particle j's velocity component a,

    B_i,(j,a) =  w_p'(r_ij) e_ij,a / N_p              (j a fluid neighbour of i)
    B_i,(i,a) = -sum_j w_p'(r_ij) e_ij,a / N_p          (i itself, if fluid)

Units: positions m, h m, n and psi dimensionless, B 1/m, B u 1/s.
"""
import math

import numba as nb
import numpy as np

from .csr import sort_row
from .operators import coordinates, offset_from


@nb.njit(cache=True, inline="always")
def _density_count_d(pos, ptr, idx, h, rows, col_base, extra_col, dens, counts, d):
    h2 = h * h
    total = 0
    for k in range(len(rows)):
        i = rows[k]
        xi, yi, zi = coordinates(pos, i, d)
        s = 0.0
        c = 0
        for q in range(ptr[i], ptr[i + 1]):
            j = idx[q]
            if j == i:
                continue
            r2 = offset_from(pos, j, xi, yi, zi, d)[3]
            if r2 >= h2 or r2 == 0.0:
                continue
            t = 1.0 - math.sqrt(r2) / h
            s += t * t
            if col_base[j] >= 0:
                c += d
        if col_base[i] >= 0:
            c += d
        if extra_col[k] >= 0:
            c += 1
        dens[k] = s
        counts[k] = c
        total += c
    return total


@nb.njit(cache=True)
def _density_count(pos, ptr, idx, h, rows, col_base, extra_col, dens, counts):
    d = pos.shape[1]
    if d == 2:
        return _density_count_d(pos, ptr, idx, h, rows, col_base, extra_col, dens, counts, 2)
    if d == 3:
        return _density_count_d(pos, ptr, idx, h, rows, col_base, extra_col, dens, counts, 3)
    return _density_count_d(pos, ptr, idx, h, rows, col_base, extra_col, dens, counts, d)


def density_rows(pos, ptr, idx, h, rows, col_base, extra_col):
    """One pass over the ``rows`` (owned pressure particles, local indices): n_i = sum_{j != i,
    r_ij < h} (1 - r_ij/h)^2 over every neighbour (dimensionless, eq. (1) before normalisation),
    and the number of entries of each row of B in ``rate_rows`` (its fluid neighbours' and its own
    velocity components, and the extra column where ``extra_col`` >= 0). Returns (n, counts, nnz)."""
    rows = np.ascontiguousarray(rows, np.int64)
    dens = np.empty(len(rows), np.float64)
    counts = np.empty(len(rows), np.int64)
    nnz = _density_count(pos, ptr, idx, h, rows, col_base, extra_col, dens, counts)
    return dens, counts, nnz


@nb.njit(cache=True, inline="always")
def _row_fill_d(pos, vel, ptr, idx, h, norm, scale, rows, col_base, extra_col, extra_val, indptr, cols, vals, rate,
                d):
    h2 = h * h
    for k in range(len(rows)):
        i = rows[k]
        xi, yi, zi = coordinates(pos, i, d)
        uxi, uyi, uzi = coordinates(vel, i, d)
        q0 = indptr[k]
        c = q0
        ox = oy = oz = 0.0
        r_sum = 0.0
        for q in range(ptr[i], ptr[i + 1]):
            j = idx[q]
            if j == i:
                continue
            ex, ey, ez, r2 = offset_from(pos, j, xi, yi, zi, d)
            if r2 >= h2 or r2 == 0.0:
                continue
            r = math.sqrt(r2)
            dw = -2.0 * (1.0 - r / h) / h / norm        # w_p'(r) / N_p (1/m)
            ex /= r
            ox -= dw * ex
            r_sum += dw * ex * (vel[j, 0] - uxi)
            if d > 1:
                ey /= r
                oy -= dw * ey
                r_sum += dw * ey * (vel[j, 1] - uyi)
            if d > 2:
                ez /= r
                oz -= dw * ez
                r_sum += dw * ez * (vel[j, 2] - uzi)
            b = col_base[j]
            if b >= 0:
                cols[c] = b
                vals[c] = scale * dw * ex
                c += 1
                if d > 1:
                    cols[c] = b + 1
                    vals[c] = scale * dw * ey
                    c += 1
                if d > 2:
                    cols[c] = b + 2
                    vals[c] = scale * dw * ez
                    c += 1
        b = col_base[i]
        if b >= 0:
            cols[c] = b
            vals[c] = scale * ox
            c += 1
            if d > 1:
                cols[c] = b + 1
                vals[c] = scale * oy
                c += 1
            if d > 2:
                cols[c] = b + 2
                vals[c] = scale * oz
                c += 1
        if extra_col[k] >= 0:
            cols[c] = extra_col[k]
            vals[c] = extra_val[k]
            c += 1
        rate[k] = r_sum
        sort_row(cols, vals, q0, c)


@nb.njit(cache=True)
def _row_fill(pos, vel, ptr, idx, h, norm, scale, rows, col_base, extra_col, extra_val, indptr, cols, vals, rate):
    d = pos.shape[1]
    if d == 2:
        _row_fill_d(pos, vel, ptr, idx, h, norm, scale, rows, col_base, extra_col, extra_val, indptr, cols, vals,
                    rate, 2)
    elif d == 3:
        _row_fill_d(pos, vel, ptr, idx, h, norm, scale, rows, col_base, extra_col, extra_val, indptr, cols, vals,
                    rate, 3)
    else:
        _row_fill_d(pos, vel, ptr, idx, h, norm, scale, rows, col_base, extra_col, extra_val, indptr, cols, vals,
                    rate, d)


def rate_rows(pos, vel, ptr, idx, h, norm, scale, rows, col_base, extra_col, extra_val, counts, int_type=np.int32):
    """CSR rows of ``scale`` B (eq. above) for the owned particles ``rows`` (local
    indices), each with one further column ``extra_col[k]`` of value
    ``extra_val[k]`` (none where extra_col < 0), and (B u)_k of the velocities
    ``vel`` of every neighbour (eq. (2), 1/s, unscaled); ``counts`` each row's
    entries (``density_rows``, the pass that reads the densities the extra values
    depend on).

    ``col_base[j]`` (local, owned + halo) is the global column of fluid j's
    first velocity component (-1: not an unknown). Returns (indptr, cols, vals, rate).
    (The bodies take the dimension as a literal, their sums in local scalars:
    ``operators.pair_offset`` says why.)"""
    rows = np.ascontiguousarray(rows, np.int64)
    indptr = np.zeros(len(rows) + 1, int_type)
    indptr[1:] = np.cumsum(counts)
    nnz = int(indptr[-1])
    cols = np.empty(nnz, int_type)
    vals = np.empty(nnz, np.float64)
    rate = np.empty(len(rows), np.float64)
    _row_fill(pos, vel, ptr, idx, h, norm, scale, rows, col_base, extra_col, np.ascontiguousarray(extra_val),
              indptr, cols, vals, rate)
    return indptr, cols, vals, rate
