"""Particle-scale velocity filter (``[velocity_filter] fraction = eps``).

After the pressure correction every fluid particle loses the fraction eps of
its deviation from the weighted least-squares *linear* fit of its fluid
neighbours' velocities within 2.1 l0 (``kernels.potential.linear_velocity_residual``,
weights 1 - r/re):

    u_i <- u_i - eps (r_i - <r>),   r_i = u_i - u_lin,i(x_i)   (m/s)

with <r> the mean of r over all fluid particles (all ranks), so the fluid's
momentum is unchanged. Any linear velocity field (uniform motion, rigid
rotation, pure strain such as the mode-2 potential flow u = U/R (x, -y))
passes untouched, also on a one-sided surface neighbourhood; a particle-
scale fluctuation loses eps of its amplitude per step. It is a numerical
filter in the spirit of XSPH (Monaghan 1989), which averages the velocity
over the neighbours, but unlike XSPH it leaves linear fields exact, so it
does not act as a viscosity on the resolved flow (the MPS viscous Laplacian
is not exact for linear fields at a free surface and damps every scale
there). It only removes the noise the scene cannot resolve: in a drop at
zero or water viscosity that noise grows at the surface until particles are
thrown off (docs/stability.md). Its effect on resolved physics is measured
in docs/stability.md section 9.
"""
from __future__ import annotations

import numpy as np

from . import Effect, fluid_sum
from ..kernels import FLUID
from ..kernels.potential import linear_velocity_residual

MASK_FLUID = np.array([True, False, False])
FIT_RADIUS = 2.1   # / l0: the PND radius, the nearest two shells of the lattice


def linear_fit_residual(state, radius):
    """(res, fluid): every owned fluid particle's deviation from the linear fit
    of its fluid neighbours' velocities within ``radius`` (m/s, (n_own, d);
    0 on other rows) and the owned fluid mask. Refreshes the halo's positions
    and velocities first (the fit reads the neighbours' u^{n+1})."""
    n = state.n_own
    fluid = state.kind[:n] == FLUID
    state.refresh_halo(pos=True, vel=True)
    res = np.zeros((n, state.dim))
    linear_velocity_residual(state.pos, state.vel, state.kind, state.ptr, state.idx, radius, MASK_FLUID, fluid, res)
    return res, fluid


class VelocityFilter(Effect):
    name = "velocity_filter"

    def __init__(self, params, scene, ctx):
        self.fraction = params.fraction
        self.radius = FIT_RADIUS * scene.l0

    def correct(self, state):
        res, fl = linear_fit_residual(state, self.radius)
        # the mean residual stays: a uniform change would alter the fluid's momentum
        total = fluid_sum(state, np.column_stack([res[fl], np.ones(int(fl.sum()))]))
        mean = total[:-1] / max(total[-1], 1.0)
        state.vel[:state.n_own][fl] -= self.fraction * (res[fl] - mean)
