"""The local arrays of one step and what the stages leave for the later ones.

Every attribute is declared here (``__slots__``: a stage cannot set an
undeclared one by a typo or as a private channel between two effects).
"""
from __future__ import annotations

import numpy as np

from .kernels import FLUID
from .kernels.neighbours import build_surface_list
from .parallel.halo import HaloPlan
from .parallel.reducer import Reducer
from .particles import Particles


class StepState:
    """Local arrays of one step: owned rows first, then halo copies."""

    __slots__ = ("n_own", "dim", "pos", "vel", "pressure", "kind", "gid", "normal", "plan", "reducer", "dt", "ctx",
                 "fluid_owned", "fluid_rows", "ptr", "idx", "ptr_pnd", "idx_pnd", "ptr_lap", "idx_lap", "pnd_n",
                 "surface_n", "pnd", "surface", "was_surface", "layer", "surface_pressure_set", "wetting_band", "diag_sum",
                 "pos_n", "order_cell", "reach")

    def __init__(self, parts: Particles, halo: Particles, plan: HaloPlan, dt, ctx, reducer: Reducer | None = None):
        self.n_own = parts.n
        self.dim = parts.dim
        self.pos = np.concatenate([parts.pos, halo.pos])
        self.vel = np.concatenate([parts.vel, halo.vel])
        self.pressure = np.concatenate([parts.pressure, halo.pressure])
        self.kind = np.concatenate([parts.kind, halo.kind])
        self.gid = np.concatenate([parts.gid, halo.gid])
        self.normal = np.concatenate([parts.normal, halo.normal])
        self.plan = plan
        self.reducer = reducer or Reducer(plan.comm)
        self.dt = dt                 # s
        self.ctx = ctx
        self.fluid_owned = self.kind[: self.n_own] == FLUID
        self.fluid_rows = np.flatnonzero(self.fluid_owned)   # the same rows as indices (10x cheaper to gather by)
        # neighbour list at r^n (radius: the largest interaction radius + skin) and
        # its sub-list within re_pnd + skin (the short-range operators)
        self.ptr = self.idx = None
        self.ptr_pnd = self.idx_pnd = None
        self.ptr_lap = self.idx_lap = None   # the sub-list within re_lap + skin, when the list reaches further
        # the lists' positions (r^n, owned + halo) and the cell side of their order (m), kept for
        # ``surface_list`` when an effect reads further between surface particles (None: pos, cutoff)
        self.pos_n = None
        self.order_cell = None
        # the longest one-step reach (m): r_halo without ``[kernel] keep_skin``, within which a term
        # may read every particle at r^n (a kept list reaches further, by an amount that varies)
        self.reach = None
        self.pnd_n = None            # PND at r^n (owned), when a term reads it
        self.surface_n = None        # free-surface flags at r^n (owned + halo), when a term reads them
        self.pnd = None              # PND at r* (owned): the PPE's, set before the surface pressures
        self.surface = None          # free-surface flags at r* (owned): the PPE's Dirichlet set
        self.was_surface = parts.surface   # the PPE's flags of the last step (owned): the surface test's memory
        self.layer = parts.layer           # the strained surface layer's thickness (owned, m; None: not kept)
        self.surface_pressure_set = False  # some rank set a surface pressure (the same on every rank)
        self.wetting_band = None     # wall-band weight psi of the contact line (owned), for its friction
        self.diag_sum: dict[str, float] = {}   # per-rank contributions to diagnostics summed over the ranks

    def laplacian_list(self):
        """(ptr, idx) of the neighbours within re_lap + skin (the Laplacian's
        operators): the sub-list when the stepper made one (a longer-range
        effect made the list longer), else the list itself."""
        return (self.ptr, self.idx) if self.ptr_lap is None else (self.ptr_lap, self.idx_lap)

    def surface_list(self, rows, points, cutoff):
        """(ptr, idx): the ``points`` (local weights, > 0: a point) within ``cutoff`` (m) of the
        owned ``rows``, at the positions of the step's lists (r^n) and in their order
        (``kernels.neighbours.build_surface_list``): the list of a term that reads further than
        the main list, but only between surface particles (the height fit, ``Effect.surface_radius``)."""
        pos = self.pos if self.pos_n is None else self.pos_n
        return build_surface_list(pos, self.gid, self.n_own, rows, points, cutoff, self.order_cell)

    def refresh_halo(self, pos=False, vel=False, pressure=False):
        """Copy the owned values of the named fields to their halo copies."""
        if self.plan.size == 1:
            return
        n = self.n_own
        names = [k for k, on in (("pos", pos), ("vel", vel), ("pressure", pressure)) if on]
        vals = self.plan.update(*[getattr(self, k)[:n] for k in names])
        for k, v in zip(names, vals):
            getattr(self, k)[n:] = v

    def halo_values(self, owned):
        """Owned array (n_own, ...) extended with its halo values (n_local, ...)."""
        if self.plan.size == 1:
            return owned
        (h,) = self.plan.update(owned)
        return np.concatenate([owned, h.astype(owned.dtype)])

    def with_halo(self, *owned):
        """The owned arrays extended with their halo values, all in one halo
        message (``halo_values`` sends one per array). Boolean masks stay boolean."""
        if self.plan.size == 1:
            return owned
        halos = self.plan.update(*owned)
        return tuple(np.concatenate([o, h.astype(o.dtype)]) for o, h in zip(owned, halos))
