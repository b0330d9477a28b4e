"""Contact-line (wetting) models of the CSF surface tension, static angle theta_0.

* ``NoContactLine``: no wetting (the scene has none);
* ``YoungContactLine`` (pressure coupling): surface particles within re_st
  of a wall (the band) take the curvature of the cap just above the band
  plus the Young contact-line term dkappa_i = (theta_0 - theta_c) psi(h_i)
  (``kernels.curvature_fit.local_contact_angle``, ``young_contact_curvature``),
  theta_c the angle at which that cap meets the wall, one value per contact
  line (``_contact_line_curvature``), and int psi ds = 1: the Laplace pressure of the
  band then carries Young's unbalanced force sigma (cos theta_0 - cos theta)
  and vanishes at theta = theta_0. It is added after the smoothing, which
  would spread it away from the wall. ``wetting.line_friction`` adds Blake's
  contact-line friction as an implicit drag of the band's velocity along
  the wall (``correct``);
* ``NavierContactLine`` (pressure coupling, ``wetting.model = "gnbc"``): the
  generalized Navier boundary condition (Qian, Wang & Sheng 2003): the band
  keeps the cap's curvature but no Young curvature term; instead the
  uncompensated Young stress sigma (cos theta_0 - cos theta_c) acts on the
  band's interface particles as a traction along the wall, and the wall's
  no-slip shear is replaced by Navier slip (slip length ``slip_length``) in a
  band of ``slip_band`` l0 around the line only (``kernels.navier_slip``);
* ``WallNormalBlend`` (force coupling, the study's wetting model): within a
  band of re_st of a wall the normal is turned to n_wet = n_w cos(theta_0) +
  t_w sin(theta_0), blended linearly from the wall (weight 1) to re_st
  (weight 0) (``kernels.curvature_fit.wetting_normals``).

Wall particles count as liquid in the colour normal (the CSF's kind mask),
so the wall does not read as a free surface.
"""
from __future__ import annotations

import math

import numpy as np

from ...kernels import FLUID, WALL
from ...kernels.cap_angle import chord_angle
from ...kernels.navier_slip import band_slip, young_traction
from ...kernels.operators import laplacian_vector
from ...kernels.curvature_fit import (contact_line_drag, local_contact_angle, lowest_in_band, outermost_surface,
                                      spread_from_points, wall_height, wetting_normals, young_contact_curvature)
from ...kernels.line_particle import line_distance_weight, line_particles


class NoContactLine:
    """No wetting: the curvature and normal pass unchanged."""

    needs_surface = False   # reads the stepper's free-surface flags at r^n (``state.surface_n``)
    repulsive_wall = False  # the surface rows' wall term pushes only (``wetting.wall_pressure``, coupling.py)

    @classmethod
    def build(cls, scene, ctx, params, band):
        """The model of ``scene.wetting`` for the CSF ``params`` (band = re_st l0, m)."""
        return cls(scene.wetting, band, params.fit_radius, scene.l0, ctx.rho)

    def accelerate(self, state, acc):
        pass

    def curvature(self, state, sel, normal, kappa):
        return kappa

    def normal(self, state, normal, sel):
        return normal

    def correct(self, state):
        pass


class WallNormalBlend(NoContactLine):
    def __init__(self, wetting, band, fit_radius, l0, rho):
        self.theta0 = math.radians(wetting.contact_angle)
        self.band = band        # re_st l0, m
        self.l0 = l0

    def normal(self, state, normal, sel):
        wn = np.zeros_like(normal)
        wetting_normals(state.pos, state.kind, state.normal, state.ptr, state.idx, normal, sel, self.theta0,
                        self.band, self.l0, wn)
        return wn


class YoungContactLine(NoContactLine):
    def __init__(self, wetting, band, fit_radius, l0, rho):
        self.theta0 = math.radians(wetting.contact_angle)
        self.line_friction = wetting.line_friction   # zeta, Pa s
        self.chord = wetting.cap_angle == "chord"    # theta_c from the cap's chord above the band
        self.line_weight = wetting.band_weight == "line"   # psi by the distance from the line particle
        self.repulsive_wall = wetting.wall_pressure == "repulsive"
        self.band = band                     # re_st l0, m
        self.fit_radius = fit_radius * l0    # m
        self.l0 = l0
        self.rho = rho

    def curvature(self, state, sel, normal, kappa):
        """kappa (owned) of the surface particles ``sel`` with the band's cap curvature and Young term.

        ``normal``: the estimate's normal (the fit's). Leaves the band weight psi in
        ``state.wetting_band`` for the friction in ``correct``.
        """
        kappa, th_w, psi = self._band_curvature(state, sel, normal, kappa)
        dk = np.zeros(state.n_own)
        young_contact_curvature(th_w, psi, self.theta0, dk)
        state.wetting_band = psi
        return kappa + dk

    def _band_curvature(self, state, sel, normal, kappa):
        """(kappa, theta_w, psi): the band weight psi and local wall angle of
        ``local_contact_angle``, then the band's cap curvature and angle
        (``_contact_line_curvature``)."""
        n = state.n_own
        th_w = np.zeros(n)
        psi = np.zeros(n)
        local_contact_angle(state.pos, state.kind, state.normal, state.ptr, state.idx, normal, kappa, sel, self.band,
                            self.l0, th_w, psi)
        kappa, th_w = self._contact_line_curvature(state, sel, normal, kappa, th_w, psi)
        if self.line_weight:
            self._line_weight(state, psi)
        return kappa, th_w, psi

    def _line_weight(self, state, psi):
        """``wetting.band_weight = "line"``: the band's psi by the distance from the nearest
        contact-line particle (``kernels.line_particle``: the outermost fluid particle of a
        wall's first layer, by its place; at any n), in place. One halo message."""
        l0 = self.l0
        line = np.zeros(state.n_own, np.bool_)
        line_particles(state.pos, state.kind, state.normal, state.ptr, state.idx, state.pnd, np.inf, self.band, l0,
                       0.5 * l0, 0.85 * l0, line)
        (line_all,) = state.with_halo(line)
        line_distance_weight(state.pos, state.ptr, state.idx, line_all, psi > 0.0, self.band, psi)

    def _contact_line_curvature(self, state, surface, nfit, kappa, th_w, psi, passes=3):
        """(kappa, theta_w) of the wall band: the cap's curvature and wall angle
        as read just above the wall's reach, for every particle of the band.

        Sources are the outermost (``outermost_surface``) band particles of the
        band's top row (h >= re_st - l0); each carries the cap's curvature
        kappa_cap (the mean kappa of the surface particles above the band within
        fit_radius, ``spread_from_points``) and the wall angle the cap implies,
        theta_c = theta_j + kappa_cap,m h_j / sin(theta_j) (``local_contact_angle``);
        ``lowest_in_band`` hands the lowest source's pair down the band
        (``passes`` x re_st along the interface). Where no source is near, the
        particle keeps its own values. With the source's own (foot-bent) kappa
        the extrapolation over h/sin(theta) ~ 5 l0 read 53 deg on a 30 deg
        contact line (R/l0 = 20).

        Why: the band's Laplace pressure integrates to sigma (int kappa ds +
        int dkappa ds). With the band's own curvature that is sigma (theta_wall
        - theta_top + theta0 - theta_w), Young's sigma (theta0 - theta_top)
        only if each particle's theta_w is the angle the interface really meets
        the wall at. It is not: the last particle rows bend (measured on a 30
        deg drop at R/l0 = 20: the lowest particles read 11-21 deg, the upper
        ones 25-33 deg, kappa < 0 there), and the band pulled the line outward
        until the drop spread to 12.6 deg; the lowest particle instead is a
        lattice corner (106 deg on a 90 deg drop at R/l0 = 10). With the cap's
        kappa_top and theta_c on the whole band the integral is kappa_top L +
        theta0 - theta_c = theta0 - theta_top exactly, whatever the foot does.
        Outermost only: voids in the disordered bottom rows flag fluid
        particles with upward normals (theta_i ~ 2 deg under a 120 deg drop).
        """
        n = state.n_own
        band, l0 = self.band, self.l0
        inband = psi > 0.0
        outer = np.zeros(n, np.bool_)
        outermost_surface(state.pos, state.kind, state.ptr, state.idx, nfit, inband, 0.5 * l0, 0.85 * l0, outer)
        h = np.zeros(n)
        wall_height(state.pos, state.kind, state.normal, state.ptr, state.idx, inband, band, l0, h)
        src = outer & (h >= band - l0)

        # the cap's curvature at a source: the mean over the surface above the band (the foot's is noise)
        kappa_all, above_all = state.with_halo(kappa, surface & ~inband)
        k_cap = np.zeros(n)
        spread_from_points(state.pos, state.ptr, state.idx, kappa_all, src, above_all, self.fit_radius, k_cap)
        th_c = np.zeros(n)
        local_contact_angle(state.pos, state.kind, state.normal, state.ptr, state.idx, nfit, k_cap, src, band, l0,
                            th_c, np.zeros(n))
        if self.chord:
            # the cap's direction from its outermost particles at and above the source, not the
            # source's own normal (fitted down into the foot): kernels.cap_angle
            top = np.zeros(n, np.bool_)
            outermost_surface(state.pos, state.kind, state.ptr, state.idx, nfit, surface & ~inband, 0.5 * l0,
                              0.85 * l0, top)
            (points,) = state.with_halo(outer | top)
            chord_angle(state.pos, state.kind, state.normal, state.ptr, state.idx, nfit, src, points, k_cap,
                        self.fit_radius, band, l0, th_c)
        # one message per pass (the band's fields together); the last pass needs no halo
        band_all, src_all, h_all, v_all = state.with_halo(inband, src, np.where(src, h, 1e300),
                                                          np.column_stack([th_c, k_cap]))
        for p in range(passes):
            h_new, v = np.zeros(n), np.zeros((n, 2))
            lowest_in_band(state.pos, state.ptr, state.idx, band_all, src_all, h_all, v_all, band, h_new, v)
            if p < passes - 1:
                h_all, v_all = state.with_halo(h_new, v)
                src_all = h_all < 1e299
        found = inband & (h_new < 1e299)
        return np.where(found, v[:, 1], kappa), np.where(found, v[:, 0], th_w)

    def correct(self, state):
        """Contact-line friction ``wetting.line_friction = zeta`` (Pa s), implicit.

        Blake's molecular-kinetic contact line: the line moves at U with a
        dissipative force zeta U per unit length, zeta U = sigma (cos theta0 -
        cos theta) in steady motion (Blake & Haynes 1969; de Gennes 1985). Spread
        over the wall band with the Young term's weight psi (int psi ds = 1),
        a band particle (mass rho l0^d, interface share psi l0^d / l0) feels
        a = -zeta psi u_par / (rho l0), u_par its velocity in the wall's plane,
        applied implicitly: u_par <- u_par / (1 + dt zeta psi / (rho l0)), so
        stable for any zeta (an explicit pressure form, sigma dkappa = zeta U
        psi / sin theta, blew up at zeta = 1 Pa s, R/l0 = 10, 150 deg). It acts
        only on a moving line, so the equilibrium angle does not depend on zeta.
        """
        psi = state.wetting_band
        if self.line_friction <= 0.0 or psi is None:
            return
        coef = self.line_friction / (self.rho * self.l0)
        contact_line_drag(state.pos, state.vel, state.kind, state.normal, state.ptr, state.idx, psi, coef,
                          state.dt, self.band, self.l0)


class NavierContactLine(YoungContactLine):
    """The generalized Navier boundary condition (Qian, Wang & Sheng 2003, Phys.
    Rev. E 68:016306; 2006, J. Fluid Mech. 564:333) on the CSF pressure coupling:

        beta u_slip = -mu d_n u_tau + sigma (cos theta0 - cos theta_c) delta_line   (Pa)

    near the line, no-slip elsewhere. Three parts:

    * the band's Laplace pressure is the cap's curvature (``_contact_line_curvature``,
      as in ``YoungContactLine``) with no Young term: the angle is not set
      through the pressure;
    * ``correct``: the band's interface particles carry the uncompensated
      Young stress sigma (cos theta0 - cos theta_c) per unit line length as a
      velocity increment along the wall (``kernels.navier_slip.young_traction``),
      theta_c the cap's angle at the wall, then the line friction if any;
    * ``accelerate``: within ``slip_band`` l0 of a contact-line particle (a
      free-surface fluid particle of a wall's first fluid layer, flagged at
      r^n) the wall part of the viscous term loses its tangential part, and
      Navier's friction beta u_t, beta = rho nu / l_s, acts on the first layer
      (``kernels.navier_slip.band_slip``), explicitly: dt nu / (l_s l0) <=
      viscous_number l0 / l_s, stable for l_s >= l0 / 5 at the viscous limit.

    A wall-normal, orientation-free construction: every direction is the
    nearest wall particle's normal.
    """

    needs_surface = True    # the contact-line particles are free-surface ones at r^n

    def __init__(self, wetting, band, fit_radius, l0, rho, sigma, nu, ctx):
        super().__init__(wetting, band, fit_radius, l0, rho)
        self.cos_theta0 = math.cos(self.theta0)
        self.traction = sigma / (rho * l0)                    # m^3/s^2 per unit psi
        self.slip_band = wetting.slip_band * l0               # m
        self.ctx = ctx
        self.friction = nu / (wetting.slip_length * l0 * l0) if nu > 0 else 0.0     # 1/s
        self.visc_coef = nu * 2 * ctx.dim / (ctx.lam * ctx.n0_lap)
        self.wall_mask = np.zeros(3, np.bool_)
        self.wall_mask[WALL] = True
        self._line = None

    @classmethod
    def build(cls, scene, ctx, params, band):
        visc = scene.viscosity
        # a "slip" viscosity has no wall shear to replace
        nu = visc.nu if visc is not None and visc.wall == "no_slip" else 0.0
        return cls(scene.wetting, band, params.fit_radius, scene.l0, ctx.rho, params.sigma, nu, ctx)

    def curvature(self, state, sel, normal, kappa):
        """The band's cap curvature, no Young term; keeps (psi, theta_c, normal) for ``correct``."""
        kappa, th_c, psi = self._band_curvature(state, sel, normal, kappa)
        state.wetting_band = psi
        self._line = (th_c, np.ascontiguousarray(normal[:state.n_own]))
        return kappa

    def accelerate(self, state, acc):
        """Navier slip instead of no-slip in the band around the contact lines (at r^n)."""
        if self.friction <= 0.0:
            return
        n, ctx, l0 = state.n_own, self.ctx, self.l0
        fluid = state.kind[:n] == FLUID
        surface = state.surface_n[:n] & fluid
        h = np.zeros(n)
        wall_height(state.pos, state.kind, state.normal, state.ptr, state.idx, fluid, ctx.re_lap, l0, h)
        line = surface & (h < 0.5 * l0)
        (line_all,) = state.with_halo(line)
        near = np.zeros(n)
        near_wall = fluid & (h < ctx.re_lap)
        spread_from_points(state.pos, state.ptr, state.idx, np.ones(len(line_all)), near_wall, line_all,
                           self.slip_band, near)
        sel = near_wall & (near > 0.0)
        wall_visc = np.zeros((n, state.dim))
        laplacian_vector(state.pos, state.kind, state.ptr, state.idx, state.vel, ctx.re_lap, self.visc_coef,
                         self.wall_mask, wall_visc)
        first = sel & (h < 0.5 * l0)
        band_slip(state.pos, state.kind, state.normal, state.ptr, state.idx, state.vel, wall_visc, sel, first,
                  self.friction, ctx.re_lap + l0, l0, acc)

    def correct(self, state):
        """The uncompensated Young stress as a traction along the wall, then the line friction."""
        psi = state.wetting_band
        if psi is not None and self._line is not None:
            th_c, nfit = self._line
            young_traction(state.pos, state.kind, state.normal, state.ptr, state.idx, nfit, psi, th_c,
                           self.cos_theta0, self.traction, state.dt, self.band, self.l0, state.vel)
        self._line = None
        super().correct(state)


class OutermostLineParticle:
    """``wetting.line_particle = "outermost"``: the PPE's free-surface set (the
    Dirichlet rows, P = sigma kappa) extended by the contact lines' particles
    found by their place (``kernels.line_particle.line_particles``: the
    outermost fluid particle of a wall's first layer), whatever their n.

    Why: the Young term reaches the line through the Laplace pressure of the
    band's surface particles. Before every slip of the 2D sessile drop the
    line particle sank into the wall lattice's pocket (n*/n0 0.6 -> 0.95-1.01),
    left the Dirichlet set (a PPE row, no Young pressure) and within 1 ms the
    line let go (docs/journal/contact_line.md 8.3). Kept in the set, it stays
    in the band (``local_contact_angle`` reads the surface particles within
    re_st of a wall) and keeps its Laplace pressure. Called by the stepper on
    the flags at r* (``extend_surface``), before the PPE's rows are built.
    """

    # kept up to this n/n0 (the buried line particle reads 0.95-1.01): above it the particle
    # is compressed and needs its PPE row to push back (R/l0 = 20, 60 deg: a kept particle
    # squeezed to 0.2 l0 by its neighbour was shot out at 6 ms; journal/contact_line.md 9)
    PND_MAX = 1.03

    def __init__(self, band, l0):
        self.band = band    # re_st l0, m: the reach of the wall search and of the fluid's first moment
        self.l0 = l0

    def __call__(self, state, surface):
        line = np.zeros(state.n_own, np.bool_)
        line_particles(state.pos, state.kind, state.normal, state.ptr, state.idx, state.pnd,
                       self.PND_MAX * state.ctx.n0, self.band, self.l0, 0.5 * self.l0, 0.85 * self.l0, line)
        return surface | line


# [wetting] line_particle -> the free-surface set's extension (None: the PND flags alone)
LINE_PARTICLES = {"flag": None, "outermost": OutermostLineParticle}

# [wetting] model -> its contact-line class (None: the CSF coupling's own, ``coupling.COUPLINGS``)
WETTING_MODELS = {"young": None, "gnbc": NavierContactLine}
