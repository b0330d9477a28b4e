"""The jump held at the interface with the interface's own curvature: the
parallel curve of the fitted particle curve (``surface_tension.interface_curvature
= "parallel"``, with ``surface_condition = "interface"``; 2D; a prototype,
docs/journal/convergence.md section 15).

The curvature estimators fit the particle centres, so they read the curvature
kappa_c of the curve through the surface particles, while the interface
condition holds the jump half a spacing beyond them. In 2D the curve at a
constant normal offset d outward of a curve of curvature kappa_c (> 0
convex) has the curvature

    kappa_s = kappa_c / (1 + kappa_c d)                           (1/m)

(the parallel curve: its radius of curvature is 1/kappa_c + d at every point;
e.g. do Carmo, Differential Geometry of Curves and Surfaces, sec. 1-7).
The offset is the interface convention of ``InterfacePressureJump``: the
interface half a spacing beyond the top of each particle's column, the fitted
curve through the column tops, so d = l0/2 for every flagged particle.

What it assumes: that the interface is the rigid offset of the particle curve.
On the moving drop it is not (section 15: the surface layer strains with the
flow, so the fluid's interface moves by the displacement extrapolated from the
centres, (R/R_c)^(n-1) of theirs for a mode n); that is why it stays opt-in.
"""
from __future__ import annotations

import numpy as np

from .coupling import InterfacePressureJump


def parallel_curve_curvature(kappa, offset):
    """kappa / (1 + kappa offset) (1/m): the curvature of the curve ``offset`` (m) outward of a curve of
    curvature ``kappa`` (1/m, > 0 convex; 2D). Where 1 + kappa offset <= 0 (a concave radius inside the
    offset: the parallel curve has a cusp) the curvature is left as it is."""
    kappa = np.asarray(kappa, np.float64)
    den = 1.0 + kappa * offset
    return np.where(den > 0.0, kappa / np.where(den > 0.0, den, 1.0), kappa)


class ParallelInterfacePressureJump(InterfacePressureJump):
    """``InterfacePressureJump`` with the jump's curvature carried from the fitted particle curve to the
    interface l0/2 beyond it: P_i = sigma kappa_s,i - delta_i n_i . grad p^(n-1)_i (Pa)."""

    def _to_the_particle(self, state, rows, normal, out):
        # out[rows] holds sigma kappa_c of the fitted curve (surface_pressure); the offset is the
        # interface depth's half spacing, the distance from the column tops to the interface
        out[rows] = self.sigma * parallel_curve_curvature(out[rows] / self.sigma, 0.5 * self.l0)
        super()._to_the_particle(state, rows, normal, out)


# scene.surface_tension.interface_curvature -> the interface coupling's class
INTERFACE_CURVATURES = {"fit": InterfacePressureJump, "parallel": ParallelInterfacePressureJump}
