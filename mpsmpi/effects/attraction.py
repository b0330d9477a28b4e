"""Surface tension from a one-sided attraction: ``surface_tension.model = "attraction"``.

After the MPH method (Kondo & Matsumoto, "Surface tension and wettability
calculation using density gradient potential in a physically consistent
particle method", CMAME 385 (2021) 114072); the constants below are derived
here, in our own normalisation (docs/journal/attraction.md has the numbers).

Energy (J/m per unit depth in 2D, J in 3D), ``kernels.attraction`` eq. (1):

    E = (a l0^(d-1) / 2) sum_i [ D_i^2 + K^2 |g_i|^2 ],   D_i = max(0, 1 - n_i),

n_i the attraction number density with the wide kernel w_a (h = 3.5 l0,
normalised so n = 1 inside the lattice), g_i = l0 grad(n)/n its gradient
estimate (the square-gradient term). The forces F_i = -dE/dx_i
(``kernels.attraction`` eq. (2)) are antisymmetric pair by pair: momentum is
conserved. The attractive pressure of MPH, P_a,i = a (n_i - 1)/l0 where
n_i < 1 and 0 elsewhere, is dE/d(n_i) per l0^d: the deficit term is that
pressure's potential.

Why it has no bulk stiffness: inside the liquid n_i >= 1 gives D_i = 0, and an
affine strain of a centrosymmetric neighbourhood leaves g_i = 0 exactly, so a
strained interior stores no energy (the pair potential of ``model =
"potential"`` stores a shear energy that outgrows the capillary one with R).
An affine strain changes the lattice sum n_i only at second order; where that
makes n_i < 1 the energy is O(strain^4).

The coefficient a (N/m), analytic: a flat lattice face holds (a/2) S per unit
area with S = sum over its layers of (D_k^2 + K^2 g_k^2)
(``lattice_sums.attraction_flat_sum``), so a = 2 sigma / S. Units: sigma N/m,
S dimensionless.

The square-gradient weight K^2 = 0.5 (dimensionless, 2D and 3D). The static
optimum is larger: an affinely strained lattice disc (sphere) stores sigma dL
(dA) at K^2 = 4 in 2D (ratio 0.951 / 1.005 / 1.009 at R/l0 = 10 / 20 / 40) and
K^2 = 3 in 3D (0.963 / 0.991 at R/l0 = 10 / 14), where the deficit term alone
stores 1.37-1.45 sigma dL (a surface elasticity of the layered lattice) and
the gradient term alone 0.92-0.98. But the gradient term drives a roughening
of the outer layer (negative Hessian modes), and in the MPS drop (P = 0 on
flagged surface particles) K^2 = 4 and K^2 = 1 collapsed the surface; K^2 =
0.5 is the largest weight that ran. Its static ratio is 1.18-1.23 (2D) and
1.39-1.40 (3D): a missed target, docs/journal/attraction.md has the tables
and the runs. ``surface_tension.gradient_weight = "stress_free"`` derives K^2
instead (:meth:`Attraction.weight`): 0.927 (2D) / 0.810 (3D), where a flat
lattice face carries no normal stress (journal section 9). The deficit term keeps the cohesion (an isolated particle has
D = 1, so evaporating costs energy); the gradient term alone would not.

Wetting: the weight c_w of liquid-solid pairs in n and g (solid = wall and
dummy particles, which carry the same energy with the same a). Against a
solid lattice that continues the liquid's, n = n_same + c_w n_other with
n_same + n_other = 1, so D = (1 - c_w) D_free and g = (1 - c_w) g_free: each
side of a liquid-solid contact holds (1 - c_w)^2 sigma, the dry solid sigma.
Young's sigma cos(theta0) = gamma_SV - gamma_SL = sigma - 2 (1 - c_w)^2 sigma
gives

    c_w = 1 - sqrt((1 - cos theta0) / 2) = 1 - sin(theta0 / 2),

(c_w = 1: complete wetting; 0.293: 90 deg; 0: 180 deg). The walls are fixed;
only fluid particles are accelerated.

Soft core (why: measured, docs/journal/attraction.md): the MPS pressure holds
nothing at flagged free-surface particles (P = 0), and the energy above is not
a minimum on the lattice surface (its Hessian over the outer layers has
negative modes for every K^2); in a drop the outer particles collapsed into
pairs at 0.66 l0 within 2.5 ms and the mode-2 restoring force was lost. MPH
holds them with its compression pressure on every particle; here a pair
energy (B A / 2)(1 - r/r_c)^2 for r < r_c = 0.9 l0 (``kernels.attraction.
core_force``), zero at r >= r_c, so it leaves the lattice and every static
check above untouched. B = 2 (dimensionless; B = 20 cut the time step 7.5x, B = 2 and
5 held the pairs at 0.89 l0 alike).

With ``[pressure] model = "mph"`` (``mpsmpi.pressure_mph``) there is no soft
core: that pressure acts on every particle, surface included (no P = 0
rows), so a collapsing pair raises its own compression psi and is pushed
apart; the attraction and the pressure are then both energies of the
positions (E_a here, E_p = V sum (kappa/2) (psi^+)^2 there), as in MPH.

Time step: the capillary limit dt <= c_cap sqrt(rho l0^3 / (2 pi sigma)), and
the soft core's dt <= c_cap sqrt(m r_c^2 / (2 pi B A)) (m = rho l0^d; its pair
stiffness is B A / r_c^2; none without the core).
"""
from __future__ import annotations

import math

import numpy as np

from . import Effect
from ..kernels import attraction as KA
from ..lattice_sums import (attraction_coefficient, attraction_difference_coefficient, attraction_norm,
                            attraction_stress_free_weight, gradient_norm)

RADIUS = 3.5            # h / l0, the attraction kernel's radius (MPH's choice)
GRADIENT_WEIGHT = {2: 0.5, 3: 0.5}   # K^2 by dimension (the largest the MPS drop survived; see above)
CORE_RADIUS = 0.9       # r_c / l0 of the soft core
CORE_STIFFNESS = 2.0   # B: the soft core's coefficient over A
# with ``[pressure] model = "mph"`` the pressure acts on every particle and holds the outer layer: no soft core
# (measured, docs/journal/attraction.md section 6: the square drop's core pressure settles without it, and the
# time step is the capillary one instead of the core's, 2.7x larger at R/l0 = 20)
CORE_STIFFNESS_MPH = 0.0


def wetting_weight(theta0_deg):
    """c_w = 1 - sin(theta0/2): the liquid-solid pair weight whose Young angle is theta0."""
    return 1.0 - math.sin(math.radians(theta0_deg) / 2.0)


class Attraction(Effect):
    name = "surface_tension"

    def __init__(self, params, scene, ctx):
        self.sigma = params.sigma
        self.l0 = scene.l0
        self.rho = ctx.rho
        self.d = ctx.dim
        self.h = RADIUS * scene.l0
        self.radius = self.h
        self.k2 = self.weight(params.gradient_weight, ctx.dim)
        self.a = self.coefficient(params.sigma, ctx.dim)
        self.A = self.a * scene.l0 ** (ctx.dim - 1)          # J/m (2D) or J per unit of the bracket
        self.norm_a = attraction_norm(ctx.dim, RADIUS)
        self.norm_g = gradient_norm(ctx.dim, RADIUS) * scene.l0   # m
        self.cross = wetting_weight(scene.wetting.contact_angle) if scene.wetting is not None else 0.0
        self.rc = CORE_RADIUS * scene.l0
        # the forces are taken at r^n, on the lists of r^n: every pair within h is in the Laplacian's
        # sub-list (within re_lap + skin, in the list's order) when h <= re_lap + skin, and every pair
        # within r_c in the short list (re_pnd + skin): the same sums on fewer entries (the list itself
        # reaches h + skin)
        self.lap_list = self.h <= ctx.re_lap + ctx.skin
        self.short_list = self.rc <= ctx.re_pnd + ctx.skin
        stiffness = CORE_STIFFNESS_MPH if scene.pressure.model == "mph" else CORE_STIFFNESS
        self.Ac = stiffness * self.A
        m = ctx.rho * scene.l0 ** ctx.dim
        self._dt = scene.time.capillary_number * math.sqrt(ctx.rho * scene.l0 ** 3 / (2 * math.pi * params.sigma))
        if self.Ac > 0:
            self._dt = min(self._dt, scene.time.capillary_number * math.sqrt(m * self.rc ** 2 / (2 * math.pi * self.Ac)))

    # the form's name in lattice_sums (its face sums)
    form = "moment"

    def gradient_weight(self, d):
        """K^2 of this model in ``d`` dimensions (``surface_tension.gradient_weight = "shipped"``)."""
        return GRADIENT_WEIGHT[d]

    def weight(self, choice, d):
        """K^2 of ``surface_tension.gradient_weight``: ``"shipped"`` the class's constant
        (:meth:`gradient_weight`), ``"stress_free"`` the weight at which a free flat lattice face carries
        no normal stress (``lattice_sums.attraction_stress_free_weight``: derived from the kernels'
        lattice sums, no run). Why the second (docs/journal/attraction.md section 9): MPH's pressure
        only pushes, so a face whose gradient term pushes its layers apart (K^2 above that weight) is
        held by nothing and reorganises, and one whose deficit term pulls them together (below it)
        compacts until the pressure holds it; in the drops either makes the MPH pressure's force
        along the mode cancel part of the attraction's (mode 3 of the difference form at K^2 = 2.5:
        1.59 - 0.89 = 0.70 of the capillary stiffness, +17 %)."""
        if choice == "stress_free":
            return attraction_stress_free_weight(d, RADIUS, self.form)
        return self.gradient_weight(d)

    def coefficient(self, sigma, d):
        """a (N/m) from sigma: the lattice-axis face holds sigma."""
        return attraction_coefficient(sigma, d, RADIUS, self.k2)

    def dt_limit(self, state):
        return self._dt

    def lists(self, state):
        """(ptr, idx) of a list at r^n that holds every pair within h (the shortest the stepper made)."""
        return state.laplacian_list() if self.lap_list else (state.ptr, state.idx)

    def fields(self, state):
        """(D, g) of the owned particles (all kinds: the solid's energy acts on the liquid)."""
        n = state.n_own
        every = np.ones(n, np.bool_)
        na = np.zeros(n)
        g = np.zeros((n, self.d))
        KA.attraction_fields(state.pos, state.kind, *self.lists(state), self.h, self.norm_a, self.norm_g,
                             self.cross, every, na, g)
        return KA.deficit_of(na), g

    def accelerate(self, state, acc):
        n = state.n_own
        D, g = self.fields(state)
        # D and g of the halo in one message: the force of i reads them for every j within h
        both = state.halo_values(np.column_stack([D, g]))
        F = np.zeros((n, self.d))
        KA.attraction_force(state.pos, state.kind, *self.lists(state), self.h, self.norm_a, self.norm_g,
                            self.cross, self.k2, np.ascontiguousarray(both[:, 0]),
                            np.ascontiguousarray(both[:, 1:]), state.fluid_owned, F)
        self._apply(state, acc, F, KA.energy_terms(D, g, self.k2).sum())

    def _apply(self, state, acc, F, energy):
        """acc += (A F + soft core) / m on the owned fluid; the energy diagnostic (energy per A)."""
        # forces -> acceleration over the particle mass rho l0^d (per unit depth in 2D); the kernels
        # write 0 on the rows they do not compute (all but the owned fluid), so the sums are added
        # whole, in place (the masked gathers and scatters of the fluid rows took 10 ms a step at 1e5)
        m = self.rho * self.l0 ** self.d
        core = 0.0
        F *= self.A / m
        if self.Ac > 0:
            Fc = np.zeros((state.n_own, self.d))
            ec = np.zeros(state.n_own)
            ptr, idx = (state.ptr_pnd, state.idx_pnd) if self.short_list else (state.ptr, state.idx)
            KA.core_force(state.pos, ptr, idx, self.rc, state.fluid_owned, Fc, ec)
            Fc *= self.Ac / m
            F += Fc
            core = self.Ac * ec.sum()
        acc += F
        # owned particles' share of the effect's potential energy (attraction + soft core);
        # the stepper sums diag_sum over ranks
        state.diag_sum["surface_energy"] = float(self.A * energy + core)


# K^2 of the difference form by dimension (docs/journal/attraction.md section 8.3). Not the static optimum:
# the affinely strained lattice disc stores sigma dL at K^2 = 8 (1.015 at R/l0 = 20), but there the square
# drop's band reorganises and its jump reads -87 %. Of the weights run (1.25, 2.5, 4, 8) 2.5 is the one whose
# drop period (+2.6 / +1.0 % at 1.3 / 3.1 % amplitude, 2-period fits) and square-drop jump (-4.2 %) meet the
# targets: a pick among four on the records themselves, at R/l0 = 20 in 2D only (3D: not run, same value)
DIFFERENCE_WEIGHT = {2: 2.5, 3: 2.5}


class DifferenceAttraction(Attraction):
    """``surface_tension.gradient = "difference"``: the square-gradient term as the pair difference of
    the deficit, ``kernels.attraction`` eq. (3),

        E = (A/2) sum_i [ D_i^2 + K^2 G_i ],   G_i = sum_j c_ij f_g(r_ij/h) (D_j - D_i)^2 / M_g,

    in place of |g_i|^2, g_i = sum_j c_ij x_ij w_g the first moment. Why (measured, journal section 8):
    the moment is nonzero on any non-centrosymmetric neighbourhood, also where the density is uniform,
    so K^2 |g|^2 is an energy of the arrangement (an ordering potential) besides the density gradient;
    with it the drop's period depended on the start amplitude. G is zero wherever D is uniform
    (D = 0 in the bulk, on any arrangement): the term is a functional of the deficit field only.
    a = 2 sigma / (S_D + K^2 S_G) (``lattice_sums.attraction_difference_face_terms``). Wetting: the
    weight c_w enters n and G as in the moment form; Young's relation was derived for the moment form
    only (not checked for this one). Two halo messages per step (D, then Phi^+)."""

    form = "difference"

    def gradient_weight(self, d):
        return DIFFERENCE_WEIGHT[d]

    def coefficient(self, sigma, d):
        return attraction_difference_coefficient(sigma, d, RADIUS, self.k2)

    def accelerate(self, state, acc):
        n = state.n_own
        every = np.ones(n, np.bool_)
        D, _ = self.fields(state)
        D_local = np.ascontiguousarray(state.halo_values(D))
        G = np.zeros(n)
        L = np.zeros(n)
        KA.difference_fields(state.pos, state.kind, *self.lists(state), self.h, self.norm_g / self.l0,
                             self.cross, D_local, every, G, L)
        phi = np.ascontiguousarray(state.halo_values(KA.difference_potential(D, L, self.k2)))
        F = np.zeros((n, self.d))
        KA.difference_force(state.pos, state.kind, *self.lists(state), self.h, self.norm_a, self.norm_g / self.l0,
                            self.cross, self.k2, D_local, phi, state.fluid_owned, F)
        self._apply(state, acc, F, 0.5 * (D * D + self.k2 * G).sum())


GRADIENTS = {"moment": Attraction, "difference": DifferenceAttraction}


def attraction_model(params, scene, ctx):
    """The attraction effect of ``surface_tension.gradient`` (``GRADIENTS``), chosen once."""
    return GRADIENTS[params.gradient](params, scene, ctx)
