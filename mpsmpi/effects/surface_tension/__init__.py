"""Surface tension (and wall wetting), as a model chosen once from the scene.

``scene.surface_tension.model`` names the class (``MODELS``):

* ``"csf"``: the continuum surface force (Brackbill et al. 1992) in the MPS
  form of the study, composed of a curvature estimator, a smoother, a
  coupling (pressure jump or body force) and a contact-line model
  (``surface_tension.csf.CSFSurfaceTension``);
* ``"potential"``: the inter-particle potential of Kondo et al. 2007
  (``mpsmpi.effects.potential.PairPotential``).

A new model is one more class and one more line in ``MODELS``, not a branch
in the others. Wetting (``scene.wetting``) modifies whichever model is
chosen; each model reads it at construction. As with the effects, only the
chosen model's module is imported.
"""
from __future__ import annotations

import importlib

# ---------------------------------------------------------------------------- scene tables
# [surface_tension] and [wetting], declared once (mpsmpi.params); the scene reader reads these
from ...params import Computed, Table, choice, flag, integer, number, only_when

# the default of the 2D CSF all-point fit; 0.3 and 0 measured worse (docs/journal/stability.md section 6).
# 3D scenes default to 0: with the fade the 3D sessile drop did not settle (theta0 = 120:
# 141 deg at 10 ms, 85 at 20; binary 115-119 from 4 ms on; docs/journal/3d.md, "The faded fit points in 3D")
SURFACE_FADE_DEFAULT = 0.1


def default_smoothing_filter(dim: int, wetting: bool, curvature: str = "fit") -> str:
    """The CSF smoothing filter of a scene that does not name one: "twicing"
    with the height fit and in 3D scenes without [wetting], "average" otherwise.

    At R/l0 = 10 the 4 averaging passes weaken the 3D drop's mode-2
    curvature (period +9.6 %, damping 95 against 50 1/s; twicing +2.9 %, 47
    1/s; Laplace sphere -2.2 / +2.1 %); the 3D contact-line band was built on
    the averaged curvature (the 120 deg sessile drop 117 -> 77 deg under
    twicing), and in 2D at R/l0 = 20 the average is the better filter (+0.8 %
    against +4.0 %). docs/journal/3d.md, "Twicing". The height fit keeps
    its modes only under twicing (the passes' radius re_st is fixed in l0):
    4 averaging passes read its static mode-2 gain at 0.88 at R/l0 = 10,
    twicing at 0.994 (docs/journal/convergence.md section 7).
    """
    return "twicing" if curvature == "height_fit" or (dim == 3 and not wetting) else "average"


def _default_surface_fade(c):
    # the 2D all-point fit fades its points by default: binary flags made every
    # flag flip jump the neighbours' Laplace pressure by ~0.4 sigma/R
    # (docs/journal/stability.md section 6); 3D keeps binary points (SURFACE_FADE_DEFAULT)
    v = c.values
    all_point_fit = v["model"] == "csf" and v["curvature"] == "fit" and v["fit_points"] == "all"
    return SURFACE_FADE_DEFAULT if all_point_fit and c.dim == 2 else 0.0


def _fade_needs_the_all_point_fit(v, given):
    all_points = (v["curvature"] == "fit" and v["fit_points"] == "all") or v["curvature"] == "height_fit"
    if v["surface_fade"] > 0 and not all_points:
        return "surface_fade", "applies to curvature = 'fit' with fit_points = 'all' or 'height_fit' only"
    return None


def _height_fit_needs_its_length(v, given):
    if v["curvature"] == "height_fit" and v["curvature_length"] is None:
        return "curvature_length", "is required with curvature = 'height_fit'"
    return None


def _height_fit_degree_in_3d(scene):
    st = scene.surface_tension
    if st.model == "csf" and st.curvature == "height_fit" and scene.dim == 3:
        if st.fit_degree != 2:
            return "fit_degree", "3D scenes fit a quadratic height (fit_degree = 2) only"
    return None


def _parallel_curve_in_2d(scene):
    st = scene.surface_tension
    if st.model == "csf" and st.interface_curvature == "parallel" and scene.dim != 2:
        return "interface_curvature", "'parallel' is 2D only (the 3D estimators give no principal curvatures)"
    if st.model == "csf" and st.interface_curvature == "strained_layer":
        if scene.dim != 2:
            return "interface_curvature", "'strained_layer' is 2D only (a prototype)"
        if st.curvature != "height_fit":
            return "interface_curvature", "'strained_layer' moves the points of curvature = 'height_fit' only"
    return None


def _fit_depth_of_the_height_fit(scene):
    st = scene.surface_tension
    if st.model == "csf" and st.surface_condition == "interface" and st.interface_depth != "column":
        if scene.dim != 2:
            return "interface_depth", f"'{st.interface_depth}' is 2D only (a prototype)"
        if st.curvature != "height_fit":
            return "interface_depth", f"'{st.interface_depth}' reads the curve of curvature = 'height_fit' only"
    return None


def _momentum_only_of_a_free_fluid(scene):
    if scene.surface_tension.conserve_momentum and (scene.walls or scene.gravity is not None):
        return "conserve_momentum", ("only for a free fluid (no [[wall]], no [gravity]): walls and gravity "
                                     "change the momentum")
    return None


def _momentum_not_of_attraction(v, given):
    if "conserve_momentum" in given and v["model"] == "attraction":
        return "conserve_momentum", "applies to model = 'potential' or 'csf' only"
    return None


def _wetting_needs_surface_tension(scene):
    if scene.surface_tension is None:
        return "", "needs the surface_tension effect (wetting corrects its direction)"
    return None


def _gnbc_needs_the_pressure_coupling(scene):
    st = scene.surface_tension
    if scene.wetting.model == "gnbc" and (st is None or st.model != "csf" or st.coupling != "pressure"):
        return "model", "'gnbc' applies to the CSF surface tension with coupling = 'pressure' only"
    return None


def _csf_pressure_coupling_only(key, off):
    """The scene check of a ``[wetting]`` key that acts on the CSF jump held by the PPE
    (``coupling = "pressure"``) only: a value other than ``off`` with any other model is refused."""
    def check(scene):
        st = scene.surface_tension
        if getattr(scene.wetting, key) != off and (st is None or st.model != "csf" or st.coupling != "pressure"):
            return key, "applies to the CSF surface tension with coupling = 'pressure' only"
        return None
    check.__name__ = f"_{key}_needs_the_pressure_coupling"
    return check


_kept_line_particle_needs_the_pressure_coupling = _csf_pressure_coupling_only("line_particle", "flag")
_chord_needs_the_pressure_coupling = _csf_pressure_coupling_only("cap_angle", "normal")
_line_weight_needs_the_pressure_coupling = _csf_pressure_coupling_only("band_weight", "particle")


def _repulsive_wall_needs_the_standard_surface_gradient(scene):
    st = scene.surface_tension
    if scene.wetting.wall_pressure != "signed" and (st is None or st.model != "csf" or st.coupling != "pressure"
                                                    or scene.pressure.surface_gradient != "standard"):
        return "wall_pressure", ("applies to the CSF surface tension with coupling = 'pressure' and "
                                 "pressure.surface_gradient = 'standard' only")
    return None


def _wetting_needs_a_wall(scene):
    return None if scene.walls else ("", "needs at least one [[wall]] to wet")


TABLES = (
    Table("surface_tension", "surface tension: CSF or inter-particle potential (docs/journal/surface_tension.md)", (
        choice("model", ("csf", "potential", "attraction"), "csf",
               "`\"csf\"`: curvature fitted to the surface particles, Laplace jump as the surface pressure of the "
               "PPE; `\"potential\"`: pair potential, C from Bakker's flat-plane sum (meets none of its accuracy "
               "targets, docs/journal/surface_tension.md 3.3-3.5); `\"attraction\"`: one-sided attraction "
               "number density (Kondo & Matsumoto 2021; experimental, docs/journal/attraction.md)"),
        number("sigma", doc="surface tension coefficient", unit="N/m", gt=0),
        choice("gradient", ("moment", "difference"), "moment",
               "attraction: the square-gradient term as `\"moment\"` (|g|^2 of the first moment of n) or "
               "`\"difference\"` (the pair difference of the deficit, K^2 = 2.5: meets the R/l0 = 20 mode-2 and "
               "square-drop records, misses mode 3; docs/journal/attraction.md section 8)"),
        choice("gradient_weight", ("shipped", "stress_free"), "shipped",
               "attraction: K^2 of the square-gradient term, the form's constant (`\"shipped\"`: moment 0.5, "
               "difference 2.5) or the weight at which a flat lattice face carries no normal stress "
               "(`\"stress_free\"`, from the kernels' lattice sums: moment 0.927 / 0.810 in 2D / 3D, difference "
               "1.970 / 1.841; docs/journal/attraction.md section 9)"),
        number("re_st", 3.1, "CSF: step-weight radius", unit="l0", ge=1.5, le=6.0),
        choice("curvature", ("fit", "count", "height_fit"), "fit",
               "CSF curvature: `\"fit\"` (fitted to the surface particles within `fit_radius`), `\"count\"` (the "
               "step-weight count n_st, SPEC.md) or `\"height_fit\"` (a height polynomial of degree `fit_degree` "
               "fitted to every flagged particle within h = `fit_scale` (l0 L^3)^(1/4) (degree 2), L = "
               "`curvature_length`: a radius growing in l0 units as l0 falls, so the static error falls with l0; "
               "docs/journal/convergence.md section 7)"),
        number("curvature_length", None, "CSF `height_fit`: the scene's curvature radius L that sets the fit "
               "radius (e.g. the drop radius); required with `height_fit`", unit="m", gt=0),
        choice("fit_length", ("scene", "local"), "scene",
               "CSF `height_fit`: the fit radius from `curvature_length` (`\"scene\"`) or per particle from "
               "its own curvature, h_i = `fit_scale` l0^(1/(p+2)) |kappa_i|^(-(p+1)/(p+2)) (p = `fit_degree`; "
               "p = 2: `fit_scale` (l0 / |kappa_i|^3)^(1/4)) clipped to [3 l0, the scene's h] (`\"local\"`, a "
               "prototype: two fits a step; docs/journal/convergence.md 13)"),
        number("fit_scale", 1.2, "CSF `height_fit`: c of the fit radius h = c l0^(1/(p+2)) L^((p+1)/(p+2)), p = "
               "`fit_degree` (p = 2: c (l0 L^3)^(1/4); at least 3 l0)", gt=0, le=3.0),
        integer("fit_degree", 2, "CSF `height_fit`: degree p of the fitted height polynomial (2D: 2 or 4; 3D: 2)",
                ge=2, le=4, valid=lambda p: None if p in (2, 4) else "must be 2 or 4"),
        choice("fit_correction", ("none", "circle", "curvature"),
               Computed(lambda c: "curvature" if c.dim == 2 else "circle", "`\"curvature\"` in 2D, `\"circle\"` in 3D"),
               "CSF `height_fit` with `fit_degree = 2`: remove the quadratic fit's truncation bias, "
               "g (kappa'' + 3 kappa^3) h^2 / 12 (`\"curvature\"`; 3D: g (kappa^3 + lap_s kappa) h^2 / 32), "
               "its circle part only (`\"circle\"`) "
               "or nothing (`\"none\"`); `kernels.height_fit.height_fit_correction`"),
        integer("smoothing", 4, "CSF: passes of curvature smoothing over the surface neighbours", ge=0),
        choice("smoothing_filter", ("average", "twicing"),
               Computed(lambda c: default_smoothing_filter(c.dim, c.tables["wetting"] is not None,
                                                           c.values["curvature"]),
                        "`\"twicing\"` with `curvature = \"height_fit\"` and in 3D scenes without `[wetting]`, "
                        "`\"average\"` otherwise"),
               "CSF: `\"average\"` (the `smoothing` passes of the surface average) or `\"twicing\"` (2 S - S^2: "
               "the passes, then the passes of the residual; keeps smooth modes: the 3D free drop's period +2.9 % "
               "instead of +9.6 %, but the 3D 120 deg sessile drop spreads under it and the 2D free drop reads "
               "+4.0 % instead of +0.8 %; docs/journal/3d.md, \"Twicing\")"),
        number("fit_radius", 4.0, "CSF: radius of the surface fit", unit="l0", ge=2.0, le=6.0),
        choice("fit_points", ("all", "outer"), "all",
               "CSF fit points: every flagged surface particle or the outermost layer only"),
        number("surface_fade", Computed(_default_surface_fade, "0.1 for the 2D CSF all-point fit, 0 (binary "
                                        "points) otherwise (3D: docs/journal/3d.md, \"The faded fit points in 3D\")"),
               "CSF all-point fit: weight fit/smoothing points by clip((beta - n/n0)/fade, 0, 1), so a particle "
               "enters and leaves the fit continuously (docs/journal/stability.md section 6)", ge=0, le=1.0),
        choice("coupling", ("pressure", "force"), "pressure",
               "CSF: `\"pressure\"` (P = sigma kappa on the surface, in the PPE) or `\"force\"` (a body force)"),
        choice("surface_condition", ("particle", "interface"), "particle",
               "CSF pressure coupling: hold P = sigma kappa at the surface particle (`\"particle\"`) or at the "
               "interface l0/2 beyond its column, extrapolated with the previous step's pressure gradient "
               "(`\"interface\"`, a prototype; docs/journal/convergence.md 7.5)"),
        choice("interface_curvature", ("fit", "parallel", "strained_layer"), "fit",
               "CSF `surface_condition = \"interface\"`: the jump's curvature, that of the curve fitted to the "
               "particle centres (`\"fit\"`) or of its parallel curve at the interface l0/2 beyond them, "
               "kappa / (1 + kappa l0/2) (`\"parallel\"`, 2D, a measured prototype, not adopted: it overshoots, mode 3 +4.4 %; "
               "`\"strained_layer\"`: the height fit through the interface points x + d n of a per-particle layer "
               "d strained with the flow, 2D, a prototype; docs/journal/convergence.md 15)"),
        choice("interface_depth", ("column", "fit", "fit_tops", "area_radius"), "column",
               "CSF `surface_condition = \"interface\"`: the depth below the interface the jump is extrapolated "
               "over, l0/2 (`interface_curvature = \"strained_layer\"`: d_i) beyond the top of the particle's column "
               "(`\"column\"`) or beyond the curve the height fit passes through, the fit's own height over the "
               "particle (`\"fit\"`) or beyond that curve by the distance the column rule gives the column tops, "
               "averaged over them (`\"fit_tops\"`) or by the one distance that puts the curve's mean radius "
               "about the fluid's centroid at the area radius (`\"area_radius\"`, one closed drop only) (all 2D, "
               "`curvature = \"height_fit\"`, prototypes: the "
               "column top overshoots below the outermost particles; docs/journal/convergence.md 18, 19)"),
        number("interface_depth_max", 0.0, "CSF `surface_condition = \"interface\"`: the largest depth below "
               "the interface the jump is extrapolated over (the depth is read along the normal within the "
               "longest neighbour radius (the halo's), so across a closing neck it reads the other drop); 0: no limit "
               "(docs/journal/convergence.md 13)", unit="l0", ge=0, le=10.0),
        number("rs", 3.1, "potential: cut-off radius", unit="l0", ge=1.5, le=6.0),
        choice("scaling", ("plain", "ishii"), "plain",
               "potential: `\"plain\"` (calibrated pair force) or `\"ishii\"` (the study's eq. 14, kept to "
               "reproduce it; not recommended)"),
        number("noise_filter", 0.0, "potential: fraction of the non-linear velocity residual removed per step",
               ge=0, le=1.0),
        flag("conserve_momentum", False, "potential and CSF: restore the fluid's momentum every step by a uniform "
             "velocity shift (a free fluid only; the MPS pressure gradient does not conserve it: "
             "docs/journal/convergence.md 16)"),
    ), checks=(
        only_when("model", "potential", "rs", "scaling", "noise_filter"),
        _momentum_not_of_attraction,
        _fade_needs_the_all_point_fit,
        only_when("model", "attraction", "gradient", "gradient_weight"),
        only_when("model", "csf", "re_st", "smoothing", "smoothing_filter", "curvature", "fit_radius", "fit_points",
                  "coupling", "surface_fade", "surface_condition", "interface_curvature"),
        only_when("coupling", "pressure", "surface_condition"),
        only_when("surface_condition", "interface", "interface_curvature", "interface_depth", "interface_depth_max"),
        only_when("curvature", "height_fit", "curvature_length", "fit_length", "fit_scale", "fit_degree",
                  "fit_correction"),
        _height_fit_needs_its_length,
    ), scene_checks=(_momentum_only_of_a_free_fluid, _height_fit_degree_in_3d, _parallel_curve_in_2d,
                     _fit_depth_of_the_height_fit), reads=("wetting",)),
    Table("wetting", "wall wetting, a modifier of the surface-tension effect", (
        number("contact_angle", doc="static contact angle theta_0", unit="degrees", gt=0, lt=180),
        choice("model", ("young", "gnbc"), "young",
               "contact-line model: `\"young\"` (the CSF coupling's own: the Young curvature term of the "
               "pressure coupling, the wall-normal blend of the force coupling) or `\"gnbc\"` (the generalized "
               "Navier boundary condition, Qian, Wang & Sheng 2003: Navier slip around the line and the "
               "uncompensated Young stress as a wall traction; CSF pressure coupling; a prototype, "
               "docs/journal/contact_line.md)"),
        number("slip_length", 1.0, "gnbc: Navier slip length l_s (friction rho nu / l_s on the wall's first layer)",
               unit="l0", ge=0.2, le=100.0),
        number("slip_band", 3.0, "gnbc: the slip band's reach from a contact-line particle (no-slip beyond)",
               unit="l0", ge=1.0, le=4.0),
        number("line_friction", 0.0, "Blake's contact-line friction zeta: a drag on the moving contact line only, "
                                     "so the equilibrium angle does not depend on it (the CSF pressure coupling; "
                                     "the potential model ignores it)", unit="Pa s", ge=0),
        choice("line_particle", ("flag", "outermost"), "flag",
               "the contact line's particle in the PPE's free-surface set and the Young band: `\"flag\"` (only "
               "while its own n < beta n0) or `\"outermost\"` (also every fluid particle of a wall's first layer "
               "with no fluid of that layer beyond it along the wall, up to n = 1.03 n0: the line particle sunk "
               "into the wall lattice's pocket reads n ~ n0 before every slip; CSF pressure coupling; "
               "docs/journal/contact_line.md section 9)"),
        choice("cap_angle", ("normal", "chord"), "normal",
               "the cap's angle theta_c at the wall that the band's Young term reads: `\"normal\"` (the band-top "
               "particle's own fitted normal, carried down by the cap's curvature) or `\"chord\"` (the "
               "least-squares line through the outermost surface particles at and above it within `fit_radius`, "
               "carried down the same way: the normal's fit reaches into the foot, which bends to theta0; CSF "
               "pressure coupling; docs/journal/contact_line.md section 10)"),
        choice("band_weight", ("particle", "line"), "particle",
               "the Young term's band weight psi (int psi ds = 1): `\"particle\"` (2 (1 - h/band)/band "
               "sin(theta_i), by the particle's height h above the wall and its own normal's angle) or `\"line\"` "
               "(2 (1 - s/band)/band, s the distance from the nearest contact-line particle, the outermost fluid "
               "particle of a wall's first layer found by its place: the receding foot's pressure is then "
               "highest at the line and pushes its particle in first; 0 with no line particle within the band; "
               "CSF pressure coupling; docs/journal/contact_line.md section 11)"),
        choice("wall_pressure", ("signed", "repulsive"), "signed",
               "the wall neighbours' term in the pressure gradient of the free-surface rows: `\"signed\"` "
               "((P_j - P_i), so a wall at a lower pressure than the particle's Laplace pressure draws it into "
               "the wall lattice) or `\"repulsive\"` (max(P_j - P_i, 0): the wall pushes and never pulls; the "
               "standard surface gradient; CSF pressure coupling; docs/journal/contact_line.md section 11)"),
    ), checks=(only_when("model", "gnbc", "slip_length", "slip_band"),),
        scene_checks=(_wetting_needs_surface_tension, _wetting_needs_a_wall, _gnbc_needs_the_pressure_coupling,
                      _kept_line_particle_needs_the_pressure_coupling, _chord_needs_the_pressure_coupling,
                      _line_weight_needs_the_pressure_coupling,
                      _repulsive_wall_needs_the_standard_surface_gradient)),
)
# ---------------------------------------------------------------------------- end of the scene tables

# model name -> (module relative to mpsmpi.effects, class)
MODELS = {
    "csf": ("surface_tension.csf", "CSFSurfaceTension"),
    "potential": ("potential", "PairPotential"),
    "attraction": ("attraction", "attraction_model"),
}


def SurfaceTension(params, scene, ctx):  # noqa: N802 (the effect registry's name for the constructor)
    """The surface-tension effect of ``params.model`` (``MODELS``)."""
    module, cls = MODELS[params.model]
    return getattr(importlib.import_module(f"mpsmpi.effects.{module}"), cls)(params, scene, ctx)
