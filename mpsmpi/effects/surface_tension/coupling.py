"""How the CSF surface tension enters the step: a pressure jump or a body force.

* ``PressureJump`` (``coupling = "pressure"``): the Young-Laplace condition
  p_liquid - p_gas = sigma kappa imposed as the PPE's Dirichlet value
  P_i = sigma kappa_i on the free-surface fluid particles instead of P = 0;
  the surface force then comes out of the implicit pressure solve instead
  of an explicit body force on a one-particle-thick layer (whose stiff,
  time-lagged coupling to the pressure below pumps energy into the surface).
  It also says how the pressure gradient of those particles is taken
  (``pressure_gradient``, the stepper's hook).
* ``BodyForce`` (``coupling = "force"``): a_i = -sigma kappa_i delta_i n_i / rho
  (m/s^2) on the free-surface fluid particles at r^n, with delta_i = 1/(l0
  eta_i), eta_i the number of flagged particles per l0^(d-1) of surface
  (plain delta = 1/l0 over-counts by eta; docs/journal/surface_tension.md).

Both record ``surface_energy`` = sigma sum_i l0^d delta_i (J; J/m in 2D).
"""
from __future__ import annotations

import numpy as np

from ...kernels import DUMMY, FLUID, MASK_FLUID, MASK_FLUID_WALL, WALL
from ...kernels import csf as K
from ...kernels.corrected_gradient import corrected_gradient_rows
from ...kernels.interface_depth import interface_depth, interface_depth_within
from ...kernels.operators import gradient_scalar_rows, repulsive_wall_gradient_rows
from .contact_line import WallNormalBlend, YoungContactLine

# a surface row whose corrective matrix has det below this fraction of a full
# lattice's (neighbours nearly on a line) keeps the standard gradient
CORRECTED_DET_FLOOR = 0.05


class PressureJump:
    needs_surface = False   # reads the flags at r* (the PPE's)

    def __init__(self, curvature, contact_line, sigma, rho, l0, surface_gradient):
        self.curvature = curvature        # curvature.SurfaceCurvature
        self.contact_line = contact_line  # contact_line.*
        self.sigma = sigma                # N/m
        self.l0 = l0
        self.surface_gradient = surface_gradient   # scene.pressure.surface_gradient: "standard" | "corrected"

    def accelerate(self, state, acc):
        pass

    def correct(self, state):
        """After the pressure correction: nothing (a coupling that keeps state advances it here)."""

    def surface_pressure(self, state, surface, out):
        """P_i = sigma kappa_i (Pa) on the owned free-surface fluid particles."""
        n = state.n_own
        surf = np.zeros(len(state.pos), np.bool_)
        surf[:n] = surface & (state.kind[:n] == FLUID)
        surf = state.halo_values(surf.astype(np.float64)[:n]).astype(np.bool_) if state.plan.size > 1 else surf
        est, kappa = self.curvature(state, surf)
        sel = surf[:n]
        kappa = self.contact_line.curvature(state, sel, est.normal, kappa)
        out[sel] = self.sigma * kappa[sel]
        self._to_the_particle(state, np.flatnonzero(sel), est, out)
        state.diag_sum["surface_energy"] = float(self.sigma * (self.l0 ** state.dim * est.kernel["delta"][sel]).sum())

    def _to_the_particle(self, state, rows, est, out):
        """The jump is held at the particle itself (``surface_condition = "particle"``); ``est`` the
        curvature estimate (``curvature.CurvatureEstimate``)."""

    def pressure_gradient(self, state, surface, grad):
        """<grad P> (Pa/m) of the owned rows when surface pressures were set.

        A free-surface particle carrying a Laplace pressure is balanced by
        the gas at P = 0 beyond it; the min shift would push it outwards
        by its pressure noise, so it takes the unshifted gradient. Wall
        particles flagged free surface (under the gas, out of the PPE, P = 0)
        are left out of it: they are not gas, and at P = 0 they pulled the
        contact-line particles along the wall (every sessile drop spread
        by 10-30 deg whatever its contact angle; docs/journal/surface_tension.md).
        Each row is computed once, with the gradient it keeps.
        """
        ctx = state.ctx
        coef = state.dim / ctx.n0
        kind_p = state.kind.copy()
        exposed = state.halo_values(surface.astype(np.float64)) > 0.5
        kind_p[exposed & (kind_p == WALL)] = DUMMY
        # the fluid rows only: the correction moves no other
        fluid = state.fluid_owned
        gradient_scalar_rows(np.flatnonzero(~surface & fluid), state.pos, state.kind, state.ptr_pnd, state.idx_pnd,
                             state.pressure, ctx.re_pnd, coef, MASK_FLUID_WALL, True, grad)
        rows = np.flatnonzero(surface & fluid)
        if self.surface_gradient == "corrected":
            # exact for a linear P on the one-sided neighbourhood, where the
            # standard form reads only ~n_i/n0 of it (docs/journal/stability.md 10.4)
            corrected_gradient_rows(rows, state.pos, kind_p, state.ptr_pnd, state.idx_pnd, state.pressure,
                                    ctx.re_pnd, coef, MASK_FLUID_WALL, CORRECTED_DET_FLOOR, grad)
        elif self.contact_line.repulsive_wall:
            # ``wetting.wall_pressure = "repulsive"``: the walls push a surface particle, never pull it in
            gradient_scalar_rows(rows, state.pos, kind_p, state.ptr_pnd, state.idx_pnd, state.pressure, ctx.re_pnd,
                                 coef, MASK_FLUID, False, grad)
            repulsive_wall_gradient_rows(rows, state.pos, kind_p, state.ptr_pnd, state.idx_pnd, state.pressure,
                                         ctx.re_pnd, coef, grad)
        else:
            gradient_scalar_rows(rows, state.pos, kind_p, state.ptr_pnd, state.idx_pnd, state.pressure, ctx.re_pnd,
                                 coef, MASK_FLUID_WALL, False, grad)


class InterfacePressureJump(PressureJump):
    """``surface_condition = "interface"`` (a prototype): the Young-Laplace
    jump held at the interface, a depth delta_i beyond the particle, by a
    first-order extrapolation with the previous step's pressure,

        P_i = sigma kappa_i - delta_i n_i . grad p^(n-1)_i     (Pa),

    delta_i from ``kernels.interface_depth`` (l0/2 beyond the top of the
    particle's column), grad p the corrected gradient of the last pressure
    at r*. Why: holding sigma kappa on particles a depth delta inside makes a
    harmonic mode pressure A (r/R)^n too large by n delta/R, the period short
    by n delta/(2R) (docs/journal/convergence.md 7.4).

    ``depth`` says where delta_i comes from: ``"column"`` as above, or ``"fit"``
    (``surface_tension.interface_depth``, a prototype): the height fit's own
    curve, delta_i = (the fitted curve's height over the particle, the fit's
    ``offset``) + ``CURVE_TO_INTERFACE`` (l0/2: the fitted curve runs through
    the centres, the interface l0/2 beyond it). Why: the column top is the
    largest projection along n_i within 0.85 l0 of the normal line, so below
    the outermost particles delta_i overshoots the curve (on the mode-3 drop at
    R/l0 = 20 the interface of those rows sat 0.29 l0 beyond R_A, the tops'
    0.05 l0), and a delta too long by e lowers a mode-n Dirichlet value by
    n e / R (docs/journal/convergence.md 18). ``"fit_tops"`` and
    ``"area_radius"`` move that curve out by one distance for every row, the
    column tops' (``_fit_depth_from_tops``) or the one that puts it at the
    drop's area radius (``_fit_depth_from_area``; journal 19).

    ``depth_max`` (m, 0: no limit) clips delta_i. Why: delta_i reads the
    column of fluid along n_i within the longest list radius (``column_depth``), so where the
    normal crosses a gap or a neck into more fluid (the crevice of two drops
    that have just touched) delta_i reads up to the reach (7.7 l0 on the
    merging pair), and the extrapolation over it, with the steep pressure
    there, ran away within 8 steps (43 m/s; docs/journal/convergence.md 13.1).
    """

    def __init__(self, curvature, contact_line, sigma, rho, l0, surface_gradient, depth_max=0.0, depth="column"):
        super().__init__(curvature, contact_line, sigma, rho, l0, surface_gradient)
        self.depth_max = depth_max
        # "column" | "fit" | "fit_tops" | "area_radius" (the scene check keeps the fits to the height fit):
        # the rule reading delta_i off the fit, chosen once (None: the column rule, ``_depth``)
        self.depth_from = depth
        self._fitted_depth = {"fit": self._fit_depth, "fit_tops": self._fit_depth_from_tops,
                              "area_radius": self._fit_depth_from_area}.get(depth)

    # m: from the curve the height fit passes through to the interface, over l0
    CURVE_TO_INTERFACE = 0.5

    def _to_the_particle(self, state, rows, est, out):
        if len(rows) == 0 or not np.any(state.pressure):
            return      # the first step: no previous pressure
        n, ctx = state.n_own, state.ctx
        normal = est.normal
        sel = np.zeros(n, np.bool_)
        sel[rows] = True
        if self._fitted_depth is None:
            depth = self._depth(state, sel, normal)
        else:
            depth = np.where(sel, np.maximum(self._fitted_depth(state, sel, est), 0.0), 0.0)
        grad = np.zeros((n, state.dim))
        corrected_gradient_rows(rows, state.pos, state.kind, state.ptr_pnd, state.idx_pnd, state.pressure,
                                ctx.re_pnd, state.dim / ctx.n0, MASK_FLUID_WALL, CORRECTED_DET_FLOOR, grad)
        if self.depth_max > 0:
            np.minimum(depth, self.depth_max, out=depth)
        out[rows] -= depth[rows] * np.einsum("ij,ij->i", normal[rows], grad[rows])


    def _curve_height(self, state, est):
        """How far beyond each owned particle the curve the height fit passes through lies (m): the fit's
        offset over the particle's own fit point (here the centre)."""
        return est.kernel["offset"]

    def _fit_depth(self, state, sel, est):
        """delta_i (m) of ``interface_depth = "fit"``: the fitted curve's height over the particle plus the
        curve's distance to the interface, ``CURVE_TO_INTERFACE`` l0."""
        return self._curve_height(state, est) + self.CURVE_TO_INTERFACE * self.l0

    # a column top: no fluid particle of its column lies further than this beyond it along n (over l0)
    TOP_TOLERANCE = 0.25

    def _fit_depth_from_tops(self, state, sel, est):
        """delta_i (m) of ``interface_depth = "fit_tops"``: the fitted curve's height over the particle plus
        the distance from the curve to the interface that the column rule gives the column tops, averaged
        over this step's tops on every rank,

            delta_i = h_i + <delta_col,j - h_j>_tops,

        h the curve height (``_curve_height``), delta_col the column depth (``_depth``). Why: the column rule
        is right at a top (l0/2 beyond the outermost particle) and overshoots below it, while the fitted
        curve is smooth but runs 0.64 l0 inside the area radius (the rows below the tops pull it in;
        docs/journal/convergence.md 18): the tops fix where the interface is, the fit carries it to every row."""
        n = state.n_own
        column = self._depth(state, sel, est.normal)
        top = np.zeros(n)
        column_depth(state, est.normal, sel, 0.0, 0.85 * self.l0, top)
        tops = sel & (top < self.TOP_TOLERANCE * self.l0)
        height = self._curve_height(state, est)
        total = state.reducer.sum(float((column - height)[tops].sum()))
        count = state.reducer.sum(float(tops.sum()))
        if count == 0:
            return column
        return height + total / count

    def _fit_depth_from_area(self, state, sel, est):
        """delta_i (m) of ``interface_depth = "area_radius"``: the fitted curve's height over the particle
        plus one distance c for every row, the one that puts the curve's mean radius about the fluid's
        centroid x_c at the area radius,

            delta_i = h_i + c,   c = R_A - <|x_i + h_i n_i - x_c|>_rows,   R_A = l0 (N / pi)^(1/2),

        N the fluid particles of every rank, the mean over the flagged rows of every rank (2D: the area
        N l0^2 is the fluid's, so the interface curve encloses it to O(eps^2) of a mode's amplitude eps).
        Why: the column rule puts the rows below a column top 0.3 l0 beyond R_A and ``"fit"`` puts every
        row 0.14 l0 inside; this is the placement at R_A with no offset that 18.2 interpolated to
        (docs/journal/convergence.md 18, 19). A measuring prototype for one closed drop: the centroid and
        N are the whole fluid's, so two drops, a wall or an open surface read a meaningless c."""
        n = state.n_own
        fluid = state.kind[:n] == FLUID
        red = state.reducer
        count = red.sum(float(fluid.sum()))
        rows = red.sum(float(sel.sum()))
        height = self._curve_height(state, est)
        if count == 0 or rows == 0:
            return self._fit_depth(state, sel, est)
        centre = np.array([red.sum(float(state.pos[:n][fluid, a].sum())) for a in range(state.dim)]) / count
        curve = state.pos[:n] + height[:, None] * est.normal[:n]
        radius = red.sum(float(np.linalg.norm(curve[sel] - centre, axis=1).sum())) / rows
        area_radius = self.l0 * np.sqrt(count / np.pi)
        return height + (area_radius - radius)

    def _depth(self, state, sel, normal):
        """delta_i (m) of the owned ``sel`` rows: l0/2 beyond the top of the particle's column."""
        depth = np.zeros(state.n_own)
        column_depth(state, normal, sel, 0.5 * self.l0, 0.85 * self.l0, depth)
        return depth


def column_depth(state, normal, sel, half, width, out):
    """``kernels.interface_depth`` of the owned ``sel`` rows into ``out`` (m), its column read over
    the fluid within the longest list radius (the halo's, ``state.order_cell``) at the lists' r^n.
    Why not over the main list: since the height fit has its own list (``StepState.surface_list``)
    the main list stops at re_st + l0 + skin, and the column read within it would change wherever
    fluid lies along the normal beyond that (the crevice of two drops that touch: the depth then
    reads the other drop, which ``depth_max`` clips); ``interface_depth_within`` finds the same
    fluid along the column only, so the reach and every result stay as they were
    (docs/journal/3d.md, session s22-d3b). The reach is the one-step reach ``state.reach``: a
    list kept over steps (``[kernel] keep_skin``) reaches further by an amount that varies
    with the steps since its build, so the column is read without it then too."""
    if state.pos_n is None or state.reach is None:      # the main list reaches that far itself
        interface_depth(state.pos, state.kind, state.ptr, state.idx, normal, sel, half, width, out)
    else:
        interface_depth_within(state.pos, state.pos_n, state.kind, normal, sel, half, width, state.reach,
                               2.0 * width, out)


class BodyForce:
    needs_surface = True    # reads the flags at r^n (the explicit terms run before the PPE)
    pressure_gradient = None

    def __init__(self, curvature, contact_line, sigma, rho, l0, surface_gradient):
        self.curvature = curvature
        self.contact_line = contact_line
        self.sigma = sigma
        self.rho = rho
        self.l0 = l0

    def accelerate(self, state, acc):
        n = state.n_own
        surf = state.surface_n & (state.kind == FLUID)
        est, kappa = self.curvature(state, surf)
        sel = surf[:n]
        normal = self.contact_line.normal(state, est.kernel["normal"], sel)
        a = np.zeros((n, state.dim))
        K.csf_acceleration(kappa, normal, self.sigma, self.rho, est.kernel["delta"], sel, a)
        acc += a
        state.diag_sum["surface_energy"] = float(self.sigma * (self.l0 ** state.dim * est.kernel["delta"][sel]).sum())

    def surface_pressure(self, state, surface, out):
        pass

    def correct(self, state):
        pass


# scene.surface_tension.coupling -> the coupling and the contact-line model that goes with it
COUPLINGS = {"pressure": (PressureJump, YoungContactLine), "force": (BodyForce, WallNormalBlend)}
