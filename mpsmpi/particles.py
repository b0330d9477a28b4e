"""The particle arrays of one rank: struct of arrays, owned particles only.

Global ids are fixed at start (fluid first, then walls) and travel with the
particle; kinds are FLUID, WALL, DUMMY (mpsmpi.kernels). To move particles
between ranks the arrays are packed into one float64 matrix (ids, kinds and
flags are exact in float64), so one buffer-based Alltoallv moves everything.

``surface`` is the particle's free-surface flag of the last step's PPE: the
memory of the surface test's hysteresis (``[surface] beta_leave``,
mpsmpi/free_surface.py). It is state like the pressure (the PPE's guess): it
travels with the particle and a checkpoint keeps it.

``layer`` is the thickness (m) of the fluid layer between a free-surface
particle and the interface, strained with the flow
(``surface_tension.interface_curvature = "strained_layer"``,
mpsmpi/effects/surface_tension/interface_curvature.py). It is None (and not
packed: the rows stay 3 d + 4 wide) unless that effect keeps it; then it
travels and is checkpointed like ``surface``.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np


@dataclass
class Particles:
    pos: np.ndarray        # (n, d) m
    vel: np.ndarray        # (n, d) m/s
    pressure: np.ndarray   # (n,) Pa
    kind: np.ndarray       # (n,) int8
    gid: np.ndarray        # (n,) int64
    normal: np.ndarray     # (n, d) wall normal into the fluid side (0 for fluid)
    surface: np.ndarray | None = None   # (n,) bool: on the free surface in the last step's PPE (None: none)
    layer: np.ndarray | None = None     # (n,) m: the strained surface layer's thickness (None: not kept)

    def __post_init__(self):
        if self.surface is None:
            self.surface = np.zeros(len(self.gid), bool)

    @staticmethod
    def columns(d, layer=False):
        """Width of a packed row in ``d`` dimensions (one more with the ``layer`` kept)."""
        return 3 * d + 4 + int(layer)

    @property
    def n(self):
        return len(self.gid)

    @property
    def dim(self):
        return self.pos.shape[1]

    def pack(self, sel=slice(None)):
        d = self.dim
        out = np.empty((len(self.gid[sel]), self.columns(d, self.layer is not None)))
        out[:, :d] = self.pos[sel]
        out[:, d:2 * d] = self.vel[sel]
        out[:, 2 * d] = self.pressure[sel]
        out[:, 2 * d + 1] = self.kind[sel]
        out[:, 2 * d + 2] = self.gid[sel]
        out[:, 2 * d + 3:3 * d + 3] = self.normal[sel]
        out[:, 3 * d + 3] = self.surface[sel]
        if self.layer is not None:
            out[:, 3 * d + 4] = self.layer[sel]
        return out

    @classmethod
    def unpack(cls, rows, d):
        return cls(pos=np.ascontiguousarray(rows[:, :d]),
                   vel=np.ascontiguousarray(rows[:, d:2 * d]),
                   pressure=np.ascontiguousarray(rows[:, 2 * d]),
                   kind=rows[:, 2 * d + 1].astype(np.int8),
                   gid=rows[:, 2 * d + 2].astype(np.int64),
                   normal=np.ascontiguousarray(rows[:, 2 * d + 3:3 * d + 3]),
                   surface=rows[:, 3 * d + 3] > 0.5,
                   layer=np.ascontiguousarray(rows[:, 3 * d + 4]) if rows.shape[1] > 3 * d + 4 else None)

    def _columns(self):
        # the arrays of the fields, the layer only when it is kept
        return [f.name for f in fields(Particles) if getattr(self, f.name) is not None]

    def take(self, sel):
        return Particles(**{k: getattr(self, k)[sel] for k in self._columns()})

    def copy(self):
        return Particles(**{k: getattr(self, k).copy() for k in self._columns()})

    def concatenate(self, other):
        """These particles followed by ``other``'s (both keep the layer or neither: every rank runs the same
        effects)."""
        return Particles(**{k: np.concatenate([getattr(self, k), getattr(other, k)]) for k in self._columns()})

    def sorted_by_gid(self):
        return self.take(np.argsort(self.gid, kind="stable"))
