"""First-order-consistent MPS gradient on chosen rows (a corrective matrix).

    <grad phi>_i = C_i^-1 sum_j (phi_j - phi_i) r_ij / |r_ij|^2 w_ij,
    C_i = sum_j w_ij r_ij (x) r_ij / |r_ij|^2                      (1/m per unit of phi)

(Randles & Libersky 1996 for SPH; in MPS e.g. Khayyer & Gotoh 2011,
Duan et al. 2019 for the free surface). It is exact for every linear field,
whatever the neighbourhood; the standard form d/n0 sum_j ... is the same
with C_i replaced by its value in a full lattice, (n0/d) I, so on a one-sided
neighbourhood (a free-surface particle, a corner) it reads only about the
fraction n_i/n0 of the gradient. Where C_i is near-singular (neighbours on a
line: det C_i below ``det_floor`` times that of (n0/d) I) the row falls back
to the standard form.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .operators import _gradient_row, pair_offset, store_row, weight


@nb.njit(cache=True, inline="always")
def _corrected_row(pos, kind, ptr, idx, phi, re, coef, mask, det_floor, i, out, d):
    # the plain sum sum_j (phi_j - phi_i) r_ij w_ij / r_ij^2 is the standard row with coef 1
    _gradient_row(pos, kind, ptr, idx, phi, re, 1.0, mask, False, i, out, d)
    g0 = out[i, 0]
    g1 = out[i, 1] if d > 1 else 0.0
    g2 = out[i, 2] if d > 2 else 0.0
    c00 = c01 = c02 = c11 = c12 = c22 = 0.0
    for p in range(ptr[i], ptr[i + 1]):
        j = idx[p]
        dx, dy, dz, r2 = pair_offset(pos, i, j, d)
        if mask[kind[j]] and r2 > 0.0:
            q = weight(np.sqrt(r2), re) / r2
            c00 += q * dx * dx
            c01 += q * dx * dy
            c02 += q * dx * dz
            c11 += q * dy * dy
            c12 += q * dy * dz
            c22 += q * dz * dz
    # det of the full-lattice matrix (n0/d) I is (1/coef)^d
    full = (1.0 / coef) ** d
    if d == 2:
        det = c00 * c11 - c01 * c01
        if det > det_floor * full:
            store_row(out, i, (c11 * g0 - c01 * g1) / det, (c00 * g1 - c01 * g0) / det, 0.0)
            return
    elif d == 3:
        a00 = c11 * c22 - c12 * c12
        a01 = c02 * c12 - c01 * c22
        a02 = c01 * c12 - c02 * c11
        det = c00 * a00 + c01 * a01 + c02 * a02
        if det > det_floor * full:
            a11 = c00 * c22 - c02 * c02
            a12 = c01 * c02 - c00 * c12
            a22 = c00 * c11 - c01 * c01
            store_row(out, i, (a00 * g0 + a01 * g1 + a02 * g2) / det, (a01 * g0 + a11 * g1 + a12 * g2) / det,
                      (a02 * g0 + a12 * g1 + a22 * g2) / det)
            return
    store_row(out, i, coef * g0, coef * g1, coef * g2)


@nb.njit(cache=True, inline="always")
def _corrected_rows(rows, pos, kind, ptr, idx, phi, re, coef, mask, det_floor, out, d):
    for k in range(len(rows)):
        _corrected_row(pos, kind, ptr, idx, phi, re, coef, mask, det_floor, rows[k], out, d)


@nb.njit(cache=True)
def corrected_gradient_rows(rows, pos, kind, ptr, idx, phi, re, coef, mask, det_floor, out):
    """The corrected gradient of ``phi`` for the owned rows ``rows`` (units of
    phi per metre); ``coef`` = d/n0 is the fallback's (and fixes the scale of
    ``det_floor``). The other rows of ``out`` are left as they are."""
    d = pos.shape[1]
    if d == 2:
        _corrected_rows(rows, pos, kind, ptr, idx, phi, re, coef, mask, det_floor, out, 2)
    elif d == 3:
        _corrected_rows(rows, pos, kind, ptr, idx, phi, re, coef, mask, det_floor, out, 3)
    else:
        _corrected_rows(rows, pos, kind, ptr, idx, phi, re, coef, mask, det_floor, out, d)
