"""Smoothing of the surface curvature: where it averages (a point set) and how
often (a filter).

A point set says over which particles one pass averages and how the result
reaches every flagged surface particle:

* ``FlaggedPoints``: the mean over the flagged surface particles within
  re_st (``kernels.csf.smooth_on_surface``); kappa is 0 elsewhere;
* ``WeightedPoints``: the mean weighted by the fade weights of the fit
  (``spread_from_points``); a particle with no weighted point near keeps its value;
* ``OuterPoints``: the mean over the outermost layer, which then hands its
  curvature down to the flagged particles below it (``spread_from_points``).

A filter applies the passes:

* ``Average``: S, ``passes`` passes of the point set's mean;
* ``Twicing``: Tukey's twicing S2 = 2 S - S^2 = S + S(1 - S). Where S keeps a
  fraction f of a mode, S2 keeps 1 - (1 - f)^2: a smooth mode (f near 1) is
  kept almost whole while the lattice noise (f near 0) is still removed. The
  average's loss of the 3D drop's mode-2 curvature lengthened its period
  (docs/journal/3d.md, "Twicing").

kappa in 1/m, radius in m.
"""
from __future__ import annotations

import numpy as np

from ...kernels.curvature_fit import (spread_from_points, spread_keeping, spread_weights, spread_with_weights,
                                      weightless_rows)


class FlaggedPoints:
    """The flagged surface particles themselves (``surface``: owned + halo flags)."""

    def __init__(self, surface):
        self.surface = surface
        self._weights = None    # (radius, spread_weights) of this step's positions

    def smooth(self, state, kappa, passes, radius):
        n = state.n_own
        weights = self._pair_weights(state, radius)
        for _ in range(passes):
            ks = np.zeros(n)
            # 0 off the flags, as the pass leaves every row it does not average
            spread_with_weights(*weights, state.halo_values(kappa), self.surface, self.surface, ks)
            kappa = ks
        return kappa

    def _pair_weights(self, state, radius):
        """The pairs and their weights once for every pass (and for twicing's second smoothing): the
        mean of ``kernels.csf.smooth_on_surface`` is ``spread_from_points`` with the flagged particles
        as the targets and the points, i.e. these weights then ``spread_with_weights`` per pass: the
        same bits, without a square root per pair and pass (8 passes a step with twicing)."""
        if self._weights is None or self._weights[0] != radius:
            self._weights = (radius, spread_weights(state.pos, state.ptr, state.idx, self.surface, self.surface, radius))
        return self._weights[1]

    def finish(self, state, kappa, radius):
        return kappa


class WeightedPoints:
    """The flagged particles weighted by ``weight`` (owned + halo; the fit's fade weights)."""

    def __init__(self, surface, weight):
        self.surface = surface
        self.weight = weight

    def smooth(self, state, kappa, passes, radius):
        n = state.n_own
        # the pairs and their weights once for the passes (the same bits as spread_from_points each pass)
        weights = spread_weights(state.pos, state.ptr, state.idx, self.surface, self.weight, radius)
        # the flagged rows with no weighted point near keep their value
        keep = np.empty(n, np.bool_)
        weightless_rows(weights[0], weights[2], self.surface, self.weight, keep)
        for _ in range(passes):
            ks = np.empty(n)
            spread_keeping(*weights, state.halo_values(kappa), self.surface, self.weight, keep, ks)
            kappa = ks
        return kappa

    def finish(self, state, kappa, radius):
        return kappa


class OuterPoints:
    """The outermost layer ``outer`` (owned + halo) of the flagged ``surface``."""

    def __init__(self, surface, outer):
        self.surface = surface
        self.outer = outer

    def smooth(self, state, kappa, passes, radius):
        return FlaggedPoints(self.outer).smooth(state, kappa, passes, radius)

    def finish(self, state, kappa, radius):
        """The outer layer keeps its kappa; the particles below it take the mean of the outer ones near."""
        ks = np.zeros(state.n_own)
        spread_from_points(state.pos, state.ptr, state.idx, state.halo_values(kappa), self.surface, self.outer,
                           radius, ks)
        return np.where(self.outer[: state.n_own], kappa, ks)


class Average:
    """S kappa: ``passes`` passes of the point set's mean."""

    def __init__(self, passes, radius):
        self.passes = passes
        self.radius = radius

    def __call__(self, state, points, kappa):
        return points.finish(state, self._passes(state, points, kappa), self.radius)

    def _passes(self, state, points, kappa):
        return points.smooth(state, kappa, self.passes, self.radius)


class Twicing(Average):
    """(2 S - S^2) kappa = S kappa + S (kappa - S kappa)."""

    def _passes(self, state, points, kappa):
        kappa_s = points.smooth(state, kappa, self.passes, self.radius)
        return kappa_s + points.smooth(state, kappa - kappa_s, self.passes, self.radius)


FILTERS = {"average": Average, "twicing": Twicing}
