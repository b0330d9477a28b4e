"""Collision model: particles closer than ``distance * l0`` that approach each
other exchange momentum with restitution ``e`` (Koshizuka et al. 1998; common
MPS practice: 0.5 l0, e = 0.2).

For a pair with unit vector n = r_ij/|r_ij| and approach speed
v_n = (u_i - u_j) . n > 0 the fluid particle i gets

    du_i = -w_ij (1 + e) m_j/(m_i + m_j) v_n n     (m_j/(m_i+m_j) = 1/2 fluid, 1 wall)

and moves by dt du_i. All changes are computed from the velocities before
the collision stage and applied together (Jacobi, not Gauss–Seidel), so the
result does not depend on particle order — sequential in-place updates are
one way a symmetric droplet loses its symmetry.

Weights: with h_i the number of approaching contacts of fluid particle i,
w_ij = 1/max(h_i, h_j) for a fluid pair and 1/h_i against a wall. Plain
Jacobi (w = 1) adds up the full impulses of simultaneous contacts and can
*create* kinetic energy (a particle running into two wall particles at once
leaves with 1.58x its energy, e = 0.2). With symmetric weights and
sum_j w_ij <= 1 the new velocity of every particle is a convex combination
of its velocity and its single-pair outcomes, each of which loses energy, so
the stage never adds kinetic energy, and it still conserves momentum.
"""
import numba as nb
import numpy as np

from . import Effect
from ..kernels import DUMMY, FLUID
from ..kernels.operators import distance2


@nb.njit(cache=True)
def _approach(pos, vel, i, j, d2):
    """Approach speed v_n > 0 of the pair (i, j) within sqrt(d2), and |r_ij|; (0, 0) otherwise."""
    d = pos.shape[1]
    r2 = distance2(pos, i, j)
    if r2 >= d2 or r2 == 0.0:
        return 0.0, 0.0
    r = np.sqrt(r2)
    vn = 0.0
    for a in range(d):
        vn += (vel[i, a] - vel[j, a]) * (pos[j, a] - pos[i, a]) / r
    return vn, r


@nb.njit(cache=True)
def contact_count(pos, vel, kind, ptr, idx, dist, out):
    """out[i] = number of approaching contacts (fluid or wall) of each owned fluid particle."""
    d2 = dist * dist
    for i in range(len(ptr) - 1):
        out[i] = 0.0
        if kind[i] != FLUID:
            continue
        for p in range(ptr[i], ptr[i + 1]):
            j = idx[p]
            if kind[j] == DUMMY:
                continue
            vn, r = _approach(pos, vel, i, j, d2)
            if vn > 0.0:
                out[i] += 1.0


@nb.njit(cache=True)
def collision_kernel(pos, vel, kind, ptr, idx, dist, restitution, contacts, dv):
    """Adds the weighted pair impulses to dv (owned rows); ``contacts`` from
    :func:`contact_count`, owned and halo rows. Returns the number of contacts."""
    d = pos.shape[1]
    d2 = dist * dist
    hits = 0
    for i in range(len(ptr) - 1):
        if kind[i] != FLUID:
            continue
        for p in range(ptr[i], ptr[i + 1]):
            j = idx[p]
            if kind[j] == DUMMY:
                continue
            vn, r = _approach(pos, vel, i, j, d2)
            if vn <= 0.0:
                continue
            if kind[j] == FLUID:
                share = 0.5 / max(contacts[i], contacts[j])
            else:
                share = 1.0 / contacts[i]
            for a in range(d):
                dv[i, a] -= (1.0 + restitution) * share * vn * (pos[j, a] - pos[i, a]) / r
            hits += 1
    return hits


class Collision(Effect):
    name = "collision"

    def __init__(self, params, scene, ctx):
        self.dist = params.distance * scene.l0
        self.e = params.restitution
        self.radius = self.dist

    def correct(self, state):
        dv = np.zeros((state.n_own, state.dim))
        state.refresh_halo(vel=True, pos=True)
        h = np.zeros(state.n_own)
        contact_count(state.pos, state.vel, state.kind, state.ptr, state.idx, self.dist, h)
        hits = collision_kernel(state.pos, state.vel, state.kind, state.ptr, state.idx, self.dist, self.e,
                                state.halo_values(h), dv)
        n = state.n_own
        state.vel[:n] += dv
        state.pos[:n] += state.dt * dv
        state.diag_sum["collisions"] = float(hits)
