"""Which PPE rows reach a Dirichlet particle through the PPE's own links.

The pressure system A P = b (pressure_poisson.py) couples row i to every
non-dummy neighbour j with w_lap(r_ij) > 0. A neighbour that is not a row (a
free-surface particle, P fixed) adds to A_ii only, so a row with such a
neighbour is strictly diagonally dominant: it is *anchored*. A connected set
of rows with no anchored row has zero row sums throughout: the block is a
pure-Neumann Laplacian, singular (P is fixed up to a constant), and hypre's
BoomerAMG set-up fails on it (measured: a detached particle pair of
``jobs/hard/strong_surface_tension.toml``, PETSc error 76, docs/stability.md 8.1).

``reach_dirichlet`` marks the rows connected to an anchor. Owned rows only;
halo entries of ``reached`` are inputs (what the neighbouring rank found), so
the caller repeats it with refreshed halo values until no rank marks more
(mpsmpi/pressure_anchoring.py).
"""
from __future__ import annotations

import numba as nb
import numpy as np

from . import DUMMY
from .operators import coordinates, offset_from, weight


@nb.njit(cache=True, inline="always")
def _reach_d(pos, kind, row_all, ptr, idx, re, reached, d):
    n_own = len(ptr) - 1
    stack = np.empty(n_own, np.int64)
    top = 0
    # seeds: unreached rows with a Dirichlet neighbour or an already reached one
    for i in range(n_own):
        if row_all[i] < 0 or reached[i]:
            continue
        x, y, z = coordinates(pos, i, d)
        for p in range(ptr[i], ptr[i + 1]):
            j = idx[p]
            if kind[j] == DUMMY or not (row_all[j] < 0 or reached[j]):
                continue
            if weight(np.sqrt(offset_from(pos, j, x, y, z, d)[3]), re) > 0.0:
                reached[i] = True
                stack[top] = i
                top += 1
                break
    new = top
    # breadth of the owned rows: the links are symmetric, so i's list holds j's
    while top > 0:
        top -= 1
        i = stack[top]
        x, y, z = coordinates(pos, i, d)
        for p in range(ptr[i], ptr[i + 1]):
            j = idx[p]
            if j >= n_own or reached[j] or row_all[j] < 0 or kind[j] == DUMMY:
                continue
            if weight(np.sqrt(offset_from(pos, j, x, y, z, d)[3]), re) > 0.0:
                reached[j] = True
                stack[top] = j
                top += 1
                new += 1
    return new


@nb.njit(cache=True)
def reach_dirichlet(pos, kind, row_all, ptr, idx, re, reached):
    """Marks in ``reached`` (bool, n_local) every owned row (``row_all >= 0``)
    connected through links with w_lap(r) > 0, r < ``re`` (m), non-dummy
    particles, to a non-row particle or to an entry already marked (owned or
    halo). Returns how many owned rows it marked. (Dimension as a literal, as
    in kernels/operators.py.)"""
    d = pos.shape[1]
    if d == 2:
        return _reach_d(pos, kind, row_all, ptr, idx, re, reached, 2)
    if d == 3:
        return _reach_d(pos, kind, row_all, ptr, idx, re, reached, 3)
    return _reach_d(pos, kind, row_all, ptr, idx, re, reached, d)
