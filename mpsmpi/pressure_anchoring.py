"""PPE rows cut off from every Dirichlet particle, found across ranks.

A fluid body without a free-surface particle cannot have detached from the
rest of the fluid, yet a close pair of particles thrown off a drop has a PND
above beta n0 and so is no free surface: its two PPE rows form a singular
block (kernels/ppe_anchoring.py). Such rows are made free surface before the
assembly (their pressure is then the scene's surface pressure, 0 or the
Laplace jump), which is what a detached body is. The sets are global (a pair
may straddle a slab edge), so the marks are exchanged through the halo until
no rank adds one.
"""
from __future__ import annotations

import numpy as np
from mpi4py import MPI

from .kernels.ppe_anchoring import reach_dirichlet


def unanchored_rows(st, row_all, re, comm):
    """Owned-row mask (n_own,) of the PPE rows with no path to a Dirichlet
    particle over links within ``re`` (m, the Laplacian's radius). Collective:
    every rank calls it (one halo refresh and one integer sum per round; one
    round on 1 rank)."""
    n = st.n_own
    reached = np.zeros(len(st.pos), np.bool_)
    reach_dirichlet(st.pos, st.kind, row_all, st.ptr, st.idx, re, reached)
    if comm.Get_size() > 1:
        while True:
            reached[n:] = st.halo_values(reached[:n].astype(np.float64))[n:] > 0.5
            new = reach_dirichlet(st.pos, st.kind, row_all, st.ptr, st.idx, re, reached)
            if comm.allreduce(int(new), op=MPI.SUM) == 0:
                break
    return (row_all[:n] >= 0) & ~reached[:n]
