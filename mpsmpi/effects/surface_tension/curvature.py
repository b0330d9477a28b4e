"""Curvature estimators of the free surface (kappa in 1/m, > 0 convex).

Every estimator runs the CSF count pipeline (``kernels.csf.surface_curvature``,
which also gives the surface delta and the count normal; the fitted ones run
only its delta, with the colour normal, ``surface_delta_colour``), then

* ``CountCurvature`` (``curvature = "count"``): keeps its curvature, read from
  the depth-corrected step-weight count n_st2 (SPEC.md; calibrated on
  lattice half-planes so a flat surface has kappa = 0);
* ``FittedCurvature`` (``curvature = "fit"``, ``fit_points = "all"``):
  replaces it by a least-squares fit of the flagged particles around each
  one in the frame of the colour normal (``kernels.curvature_fit``), with
  the fit points optionally faded in by their PND (``surface_fade``);
* ``OuterFittedCurvature`` (``fit_points = "outer"``): fits the outermost
  layer only, whose curvature the particles below it then take.
* ``HeightFitCurvature`` (``curvature = "height_fit"``): a height fit of
  every flagged particle within a radius that grows in l0 units as l0 falls,
  h = c (l0 L^3)^(1/4), with its truncation bias removed
  (``kernels.height_fit``): the one whose static error falls with l0
  (docs/journal/convergence.md section 7).

``SurfaceCurvature`` is an estimator followed by a smoother
(``smoothing.FILTERS``) over the point set the estimator used.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ...kernels import csf as K
from ...kernels.curvature_fit import fitted_curvature_points, outermost_surface, surface_fade_weight
from ...kernels.height_fit import height_fit_correction, height_fit_curvature
from .smoothing import FILTERS, FlaggedPoints, OuterPoints, WeightedPoints


class CurvatureEstimate(NamedTuple):
    kernel: dict            # ``surface_curvature``'s arrays (owned): "delta" (1/m), "normal", ...
    kappa: np.ndarray       # (owned) 1/m
    normal: np.ndarray      # (owned, d) the normal of the estimate: the fit's, else the count pipeline's
    points: object          # the point set the smoother averages over (``smoothing``)


class CountCurvature:
    #: reads the calibrated reference of ``csf_constants`` (its lattice half-plane runs, ~0.4 s
    #: at start-up in 2D); the fitted estimators read only the constants' radii
    calibrated = True

    def __init__(self, params, consts, mask, l0, n0, beta):
        self.consts = consts    # kernels.csf.csf_constants
        self.mask = mask        # kinds counted as liquid
        self.l0 = l0
        # how far the estimator reads (m): the neighbour list must reach it
        self.reach = params.fit_radius * l0
        # how far it reads between surface particles only, on its own list (StepState.surface_list; m)
        self.surface_reach = 0.0

    def _kernel(self, state, surface):
        return K.surface_curvature(state.pos, state.kind, state.ptr, state.idx, surface, self.l0, self.consts,
                                   mask=self.mask)

    def estimate(self, state, surface):
        """``surface``: flags of the owned and halo particles."""
        out = self._kernel(state, surface)
        return CurvatureEstimate(out, out["kappa"], out["normal"], FlaggedPoints(surface))


class FittedCurvature(CountCurvature):
    """Fit over every flagged particle; with ``fade`` > 0 the points are weighted by
    p_i = clip((beta - n_i/n0)/fade, 0, 1).

    Why the fade: the flag n_i < beta n0 switches a particle into the fit's
    point set at once; on zero_viscosity that alone (positions fixed) moved
    the kept surface particles' sigma kappa by 46 Pa rms before smoothing and
    18 Pa after it (median over flip steps; sigma/R = 72.8 Pa), the whole
    jump of the run's flip steps (docs/journal/stability.md section 6). With
    p -> 0 at the threshold a particle enters and leaves the fit
    continuously. The Dirichlet set itself (the flag) is unchanged. A
    particle flagged only by the neighbour-count test (n_i >= beta n0) gets
    p = 0: it is a target of the fit, not a point of it.
    """

    calibrated = False   # the fit replaces the count curvature: only re_st of the constants is read

    def __init__(self, params, consts, mask, l0, n0, beta):
        super().__init__(params, consts, mask, l0, n0, beta)
        self.fit_radius = params.fit_radius * l0   # m
        self.fade = params.surface_fade
        self.n0 = n0
        self.beta = beta

    def _delta_and_normal(self, state, surface):
        """({"delta", "normal"}, colour normal): the fit replaces the count curvature, so of the count
        pipeline only the delta (in the count normal's frame) is read; the estimate's normal is the colour
        normal within re_st. Both from one pass (``K.surface_delta_colour``); "normal" is the colour's."""
        delta, colour = K.surface_delta_colour(state.pos, state.kind, state.ptr, state.idx, surface, self.l0,
                                               self.consts, mask=self.mask)
        return {"normal": colour, "delta": delta}, colour

    def _fit(self, state, normal_all, surface, points):
        n, d = state.n_own, state.dim
        ghosts = np.zeros((n, 0, d))
        n_ghost = np.zeros(n, np.int64)
        kappa = np.zeros(n)
        nfit = np.zeros((n, d))
        fitted_curvature_points(state.pos, state.ptr, state.idx, normal_all, surface, points, self.fit_radius,
                                2.0 / self.l0, ghosts, n_ghost, kappa, nfit)
        return kappa, nfit

    def _fade_weights(self, state, surface):
        """Fade weights of the owned particles (0 off the flags) from the PND the flags
        came from: r*'s in the pressure coupling (set before the surface pressures),
        r^n's in the force coupling (the explicit terms run before the PPE)."""
        n = state.n_own
        w = np.zeros(n)
        pnd = state.pnd if state.pnd is not None else state.pnd_n
        surface_fade_weight(pnd, self.n0, self.beta, self.fade, surface[:n], w)
        return w

    def estimate(self, state, surface):
        out, normal = self._delta_and_normal(state, surface)
        if self.fade > 0:   # the normals and the fade weights in one halo message
            normal_all, weight = state.with_halo(normal, self._fade_weights(state, surface))
            points, fit_points = WeightedPoints(surface, weight), weight
        else:
            normal_all = state.halo_values(normal)
            points, fit_points = FlaggedPoints(surface), surface
        kappa, nfit = self._fit(state, normal_all, surface, fit_points)
        return CurvatureEstimate(out, kappa, nfit, points)


class OuterFittedCurvature(FittedCurvature):
    """Fit over the outermost layer (``outermost_surface``, depth l0/2, width 0.85 l0); no fade."""

    def estimate(self, state, surface):
        n = state.n_own
        out, normal = self._delta_and_normal(state, surface)
        sel = surface[:n]
        normal_all = state.halo_values(normal)
        outer = np.zeros(n, np.bool_)
        outermost_surface(state.pos, state.kind, state.ptr, state.idx, normal, sel, 0.5 * self.l0, 0.85 * self.l0,
                          outer)
        outer = state.halo_values(outer.astype(np.float64)) > 0.5
        kappa, nfit = self._fit(state, normal_all, outer, outer)
        nfit[~outer[:n]] = normal[~outer[:n]]
        return CurvatureEstimate(out, kappa, nfit, OuterPoints(surface, outer))


def height_fit_radius(scale, l0, length, degree, floor):
    """h = scale l0^(1/(p+2)) L^((p+1)/(p+2)), at least ``floor`` (m), p = ``degree`` (2 or 4).

    It balances the staircase noise of the lattice points, ~ l0/h^2, against
    the truncation bias of the degree-p height fit, ~ h^p/L^(p+1) (L the
    scene's curvature radius): both then fall as (l0/L)^(p/(p+2)) relative
    to 1/L, and h grows in units of l0 as (L/l0)^((p+1)/(p+2)) (p = 2: h ~
    (l0 L^3)^(1/4); docs/journal/convergence.md section 7).
    """
    return max(scale * l0 ** (1.0 / (degree + 2)) * length ** ((degree + 1.0) / (degree + 2)), floor)


class HeightFitCurvature(FittedCurvature):
    """``curvature = "height_fit"``: a polynomial height function of degree
    ``fit_degree`` fitted to every flagged surface particle (weight 1, or the
    PND fade weight of ``surface_fade`` > 0 as in ``FittedCurvature``) within
    a radius that grows in units of l0 as l0 falls (``height_fit_radius``,
    ``kernels.height_fit``), its truncation bias removed (``fit_correction``)."""

    # fewer than ~3 l0 leaves too few points for a degree-4 fit on a lattice
    MIN_RADIUS = 3.0    # l0

    def __init__(self, params, consts, mask, l0, n0, beta):
        super().__init__(params, consts, mask, l0, n0, beta)
        self.fit_radius = height_fit_radius(params.fit_scale, l0, params.curvature_length, params.fit_degree,
                                            self.MIN_RADIUS * l0)
        self.degree = params.fit_degree
        self.scale = params.fit_scale
        self.correction = params.fit_correction
        # the fit reads flagged points only: its own list over them, so the main list need not reach h
        # (``reach`` stays fit_radius l0, which a contact line's cap reads; the colour normal reads
        # within re_st, which the effect's radius covers)
        self.surface_reach = self.fit_radius
        # (state, normal_all) -> the fit's points (n_local, d), m; None: the particle centres.
        # Set by a coupling that reads the curvature on another curve (interface_curvature.py)
        self.fit_positions = None
        self._offset = None     # the last fit's curve height over each owned particle's point (m)

    def estimate(self, state, surface):
        """The fitted estimate; its ``kernel["offset"]`` (owned, m) is how far beyond each particle's own
        fit point the fitted curve passes (``kernels.height_fit``), for an interface depth read off the fit."""
        est = super().estimate(state, surface)
        est.kernel["offset"] = self._offset
        return est

    def _fit(self, state, normal_all, surface, fit_points):
        return self._fit_within(state, normal_all, surface, fit_points, np.full(state.n_own, self.fit_radius))

    def _fit_within(self, state, normal_all, surface, fit_points, radius):
        """The fit of every owned flagged particle i within its radius h_i = ``radius[i]`` (m)."""
        n = state.n_own
        pos = state.pos if self.fit_positions is None else self.fit_positions(state, normal_all)
        pts = np.asarray(fit_points, np.float64)   # the flags as weights 1 / 0, or the fade weights
        kappa = np.zeros(n)
        nfit = np.zeros((n, state.dim))
        quartic = np.zeros(n)
        self._offset = np.zeros(n)
        kmax = 2.0 / self.l0
        # the points within h of the targets, at the lists' r^n and in their order (the skin covers the
        # move to r*, as it does for the main list); h_i <= fit_radius
        ptr, idx = state.surface_list(surface, pts, self.fit_radius + state.ctx.skin)
        height_fit_curvature(pos, ptr, idx, normal_all, surface, pts, radius, self.degree, kmax,
                             kappa, nfit, quartic, self._offset)
        if self.correction != "none" and self.degree == 2:
            fitted = state.halo_values(kappa) if self.correction == "curvature" else kappa
            kappa = np.zeros(n)
            height_fit_correction(pos, ptr, idx, normal_all, surface, pts, radius, fitted, quartic,
                                  self.correction == "curvature", kmax, kappa)
        return kappa, nfit


class LocalHeightFitCurvature(HeightFitCurvature):
    """``fit_length = "local"`` (a prototype): the height fit with a radius per
    particle from its own curvature. A first fit within the scene's radius
    h_L (``curvature_length`` L, now the largest radius of curvature the fit
    is sized for) reads kappa_i; the second fits within

        h_i = c l0^(1/(p+2)) |kappa_i|^(-(p+1)/(p+2)),  clipped to [3 l0, h_L]

    (``height_fit_radius`` with L = 1/|kappa_i|: the same balance of lattice
    noise against truncation bias, at the particle's own curvature). Why: a
    scene with no single radius (a neck, a retracting rim, a stretched drop's
    tip) has places curved far more than 1/L, where h_L spans the feature
    (docs/journal/convergence.md 13). The first pass is within the same step
    (not the previous step's curvature, which would have to travel with the
    particles), unsmoothed; the cost is two fits a step."""

    def _fit(self, state, normal_all, surface, fit_points):
        n = state.n_own
        cap = np.full(n, self.fit_radius)
        first, _ = self._fit_within(state, normal_all, surface, fit_points, cap)
        p = self.degree
        with np.errstate(divide="ignore"):
            local = self.scale * self.l0 ** (1.0 / (p + 2)) * np.abs(first) ** (-(p + 1.0) / (p + 2))
        radius = np.clip(local, self.MIN_RADIUS * self.l0, self.fit_radius)
        return self._fit_within(state, normal_all, surface, fit_points, radius)


class SurfaceCurvature:
    """An estimator and a smoother: ``(estimate, smoothed kappa)`` of the flagged particles."""

    def __init__(self, estimator, smoother):
        self.estimator = estimator
        self.smoother = smoother

    def __call__(self, state, surface):
        est = self.estimator.estimate(state, surface)
        return est, self.smoother(state, est.points, est.kappa)


# (curvature, fit_points of "fit" | fit_length of "height_fit") -> estimator; the count estimator has neither
ESTIMATORS = {("count", None): CountCurvature, ("fit", "all"): FittedCurvature, ("fit", "outer"): OuterFittedCurvature,
              ("height_fit", "scene"): HeightFitCurvature, ("height_fit", "local"): LocalHeightFitCurvature}


def _estimator_class(params):
    variant = {"fit": params.fit_points, "height_fit": params.fit_length}.get(params.curvature)
    return ESTIMATORS[(params.curvature, variant)]


def needs_calibration(params):
    """Whether the curvature the parameters name reads the calibrated reference of
    ``kernels.csf.csf_constants`` (only the count curvature does)."""
    return _estimator_class(params).calibrated


def build_surface_curvature(params, consts, mask, l0, n0, beta):
    """The curvature pipeline the scene's ``surface_tension`` parameters name
    (``ESTIMATORS``, ``smoothing.FILTERS``); n0 the PND of the full lattice, beta the free-surface threshold."""
    estimator = _estimator_class(params)(params, consts, mask, l0, n0, beta)
    smoother = FILTERS[params.smoothing_filter](params.smoothing, consts.re_st * l0)
    return SurfaceCurvature(estimator, smoother)
