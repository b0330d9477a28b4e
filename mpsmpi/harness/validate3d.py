"""3D validation cases of ``make validate`` (issue 7): the same records as
:mod:`mpsmpi.harness.validate`, into the same ``results/validation/summary.json``.

Cases (scenes under ``jobs/3d/``, all small: R/l0 = 10 drops of ~4200 particles)

* ``hydrostatic_3d``: bottom pressure of a still tank vs ``rho g H`` (5 %);
* ``dam_break_3d``: surge front vs Martin & Moyce (1952), every point with T <= 3 (10 %);
* ``laplace_sphere_3d[model=...]``: pressure inside a sphere vs ``2 sigma / R`` (5 %);
* ``droplet_oscillation_3d[model=...]``: mode-2 period vs Lamb,
  ``omega^2 = n (n-1)(n+2) sigma / (rho R^3)``, with the viscous correction (5 %);
  the damping rate and the x-mirror error are reported;
* ``sessile_drop_3d[theta0=...,model=...]``: equilibrium contact angle of a
  sessile drop from a sphere fit of its surface particles vs theta_0 (5 deg).

The attraction model (issue 25) runs the Laplace sphere, the R/l0 = 10 mode-2 drop and the
sessile drops with the 2D attraction records' configuration (``cases.ATTRACTION_MPH``).

``python -m mpsmpi.harness.validate --only droplet_oscillation_3d`` runs one of them;
``python -m mpsmpi.harness.validate3d`` runs the 3D cases only. The cases are
declared in ``CASES`` (a list of :class:`~mpsmpi.harness.cases.Case` per
group) below their measures.
"""
from __future__ import annotations

import sys
from functools import partial

import numpy as np

from . import cases, drops
from .cases import ATTRACTION_MPH, ATTRACTION_WETTING, OUT, SURFACE_MODELS, Case
from .records import G, period_record, record, run_info, still_tank_records

MODELS = ("csf", "potential")


def free_drop_overrides(model):
    """Scene overrides of a free (wall-less) drop for ``model``: those of the
    2D free drops (``cases.SURFACE_MODELS``: the potential model with
    ``POTENTIAL_STABILISERS``, docs/journal/surface_tension.md 3.3); without
    them the 3D Laplace sphere diverged at 1.19 ms, with them it runs to t_end."""
    return dict(dict(SURFACE_MODELS)[model])


def dam_break_3d(case, sc, out):
    """3D surge front vs Martin & Moyce (1952) on their normalised clock, per series;
    the front of the fluid body in each frame, as in 2D (:func:`analysis.dam_break.body_front`,
    :func:`analysis.dam_break.martin_moyce_records`; reported: :func:`analysis.dam_break.table2_records`)."""
    from analysis.dam_break import front_series, martin_moyce_records, table2_records
    from ..output import open_frames

    f0 = sc.fluids[0]
    a = f0.hi[0] - f0.lo[0]
    t, front = front_series(open_frames(out), sc.l0)
    info = run_info(out)
    return (martin_moyce_records(case, t, front, a, G, f0.lo[0], record, info)
            + table2_records(case, t, front, a, G, f0.lo[0], record, info))


def laplace_jump(positions, pressure, radius, inner=0.5):
    """Mean pressure (Pa) of the particles within ``inner * radius`` of the centroid."""
    x = np.asarray(positions, float)
    r = np.linalg.norm(x - x.mean(axis=0), axis=1)
    return float(np.asarray(pressure, float)[r < inner * radius].mean())


def laplace_sphere_3d(case, sc, out):
    """Pressure inside a sphere vs the Young-Laplace jump 2 sigma / R (5 %)."""
    from ..lattice_sums import potential_coefficient, potential_flat_pressure
    from ..output import open_frames

    R = sc.fluids[0].semi_axes[0]
    sigma = sc.surface_tension.sigma
    fr = open_frames(out)
    last = range(max(0, len(fr.time) - 3), len(fr.time))
    p_in = float(np.mean([laplace_jump(fr.position.values[k], fr.pressure.values[k], R) for k in last]))
    if sc.surface_tension.model == "potential":
        C = potential_coefficient(sigma, sc.l0, sc.surface_tension.rs * sc.l0, 3)
        p_in -= potential_flat_pressure(3, sc.surface_tension.rs, C, sc.l0)
    ref = 2 * sigma / R
    return [record(case, "Laplace jump (Pa) 2 sigma/R, inner half radius, last 3 frames", ref, p_in,
                   (p_in - ref) / ref, 0.05, run_info(out))]


def droplet_oscillation_3d(case, sc, out):
    """3D mode-2 period (5 %) and damping vs Lamb, and the x-mirror error."""
    from analysis.oscillation import fit_damped_oscillation
    from analysis.symmetry import mirror_error
    from ..output import open_diagnostics, open_frames

    T_ref, damping_ref = drops.lamb_reference(sc)      # the quantity is Lamb 3D with the viscous correction
    info = run_info(out)
    d = open_diagnostics(out)
    fit = fit_damped_oscillation(d.time.values, d.deformation.values)
    fr = open_frames(out)
    R = float(np.mean(sc.fluids[0].semi_axes))
    k = int(np.argmin(np.abs(fr.time.values - 2 * T_ref)))
    m = mirror_error(fr.position.values[0], fr.position.values[k], R)
    return [period_record(case, T_ref, fit, info, 0.05, "mode-2 period (s), Lamb 3D with viscous correction"),
            record(case, "amplitude damping rate (1/s), (n-1)(2n+1)nu/R^2", damping_ref, fit["damping"],
                   (fit["damping"] - damping_ref) / damping_ref, None, info),
            record(case, f"x-mirror error / R at t = {float(fr.time[k]) * 1e3:.2f} ms", 0.0, m, m, None, info)]


def sessile_angle(sc, x, wall):
    """Contact angle (deg) of a 3D sessile drop's fluid positions ``x`` (sphere fit),
    ``wall`` the run's wall frames (``open_frames(out, group="wall")``)."""
    from analysis.contact_angle import contact_angle_3d
    from analysis.contact_angles import surface_flags

    surf = surface_flags(x, wall.position.values, sc.l0, sc.kernel.re_pnd, sc.surface.beta, wall.kind.values,
                         sc.surface.count_ratio)
    z_wall = sc.walls[0].lo[2]
    # particle centres lie l0/2 inside the liquid's surface (analysis.contact_angle.contact_angle_3d)
    return contact_angle_3d(x[surf], z_wall, exclude_below=1.5 * sc.l0, offset=0.5 * sc.l0)


def cap_angles(sc, x):
    """(apex, wetted) contact angles (deg) of the spherical caps with the fluid
    positions' volume (particle count x l0^3) and their apex height (top centre +
    l0/2) or wetted radius (``analysis.contact_angle.wetted_radius_3d``)."""
    from analysis.contact_angle import cap_angle_from_height, cap_angle_from_wetted_radius, wetted_radius_3d

    z_wall = sc.walls[0].lo[2]
    V = len(x) * sc.l0 ** 3
    apex = cap_angle_from_height(V, float(x[:, 2].max()) - z_wall + 0.5 * sc.l0)
    return apex, cap_angle_from_wetted_radius(V, wetted_radius_3d(x, z_wall, sc.l0))


def shape_note(fit_deg, apex_deg, wetted_deg, tolerance=5.0):
    """A warning for a sessile record whose fitted angle (the cap above the line) and
    apex-height angle (the whole drop) differ by more than ``tolerance`` deg, else ""."""
    if abs(apex_deg - fit_deg) <= tolerance:
        return ""
    return (f"the whole drop reads {apex_deg:.1f} deg by its apex ({wetted_deg:.1f} by its wetted radius) "
            f"against the fit's {fit_deg:.1f}: the fitted cap is not the drop's shape")


def sessile_drop_3d(case, sc, out):
    """Equilibrium contact angle of a 3D sessile drop vs theta_0 (5 deg), from its last frame."""
    from ..output import open_frames

    theta = sc.wetting.contact_angle
    x = open_frames(out, frames=slice(-1, None)).position.values[0]     # the last frame
    res = sessile_angle(sc, x, open_frames(out, group="wall", frames=slice(-1, None)))
    info = run_info(out)
    apex, wet = cap_angles(sc, x)
    # the sphere fit reads the cap above 1.5 l0 only: a drop whose contact line has not
    # moved can show the target angle there (the 120 deg CSF drop, docs/journal/3d.md, "Sessile drops:
    # the shape"); the equal-volume caps through the apex and on the wetted radius read the
    # whole drop (reported: lattice caps read 59.8-60.1 / 120.2-120.7 and 57-59 / 113-116 deg
    # for 60 / 120 by them, tests/test_3d_runs.py)
    fit = record(case, "equilibrium contact angle (deg), sphere fit", theta, res["angle_deg"],
                 res["angle_deg"] - theta, 5.0, info)
    note = shape_note(res["angle_deg"], apex, wet)
    if note:
        fit["note"] = note
    return [fit,
            record(case, "apex-height cap angle (deg), equal-volume spherical cap",
                   theta, apex, apex - theta, None, info),
            record(case, "wetted-radius cap angle (deg), equal-volume spherical cap",
                   theta, wet, wet - theta, None, info)]


# ---------------------------------------------------------------------------- the 3D cases

CASES = {
    # bottom pressure of the 3D tank vs rho g H, averaged over the last 0.1 s (5 %)
    "hydrostatic_3d": [Case("hydrostatic_3d", "jobs/3d/hydrostatic.toml", "bottom pressure",
                            partial(still_tank_records, window=0.1))],
    "dam_break_3d": [Case("dam_break_3d", "jobs/3d/dam_break.toml", "front position", dam_break_3d)],
    "laplace_sphere_3d": [Case(f"laplace_sphere_3d[model={model}]", "jobs/3d/laplace_sphere.toml",
                               "Laplace pressure jump (Pa)", laplace_sphere_3d, free_drop_overrides(model))
                          for model in MODELS],
    "droplet_oscillation_3d": [Case(f"droplet_oscillation_3d[model={model}]", "jobs/3d/droplet_oscillation.toml",
                                    "mode-2 period (s)", droplet_oscillation_3d, free_drop_overrides(model))
                               for model in MODELS]
    # the free drop's default smoothing is twicing (mpsmpi.effects.surface_tension.default_smoothing_filter); the plain
    # average, the default of the wetting scenes, is recorded beside it (docs/journal/3d.md, "Twicing")
    + [Case("droplet_oscillation_3d[model=csf,smoothing_filter=average]", "jobs/3d/droplet_oscillation.toml",
            "mode-2 period (s)", droplet_oscillation_3d,
            {**free_drop_overrides("csf"), "surface_tension.smoothing_filter": "average"})]
    # issue 24: the small-amplitude drop at R/l0 = 10 and 20 (mpsmpi.harness.drops)
    + drops.CASES_3D,
    "sessile_drop_3d": [Case(f"sessile_drop_3d[theta0={theta},model={model}]", "jobs/3d/sessile_drop.toml",
                             "equilibrium contact angle (deg)", sessile_drop_3d,
                             {"surface_tension.model": model, "wetting.contact_angle": float(theta)})
                        for model in MODELS for theta in (60, 120)],
}


# ---------------------------------------------------------------------------- issue 25: attraction + MPH in 3D
# the 2D attraction records' configuration (cases.ATTRACTION_MPH; the stress-free weight is the 3D face's, K^2 =
# 0.810) on the CSF records' scenes, nothing else changed: the Laplace sphere and the sessile drops as they are
# (the sessile scene's line_friction belongs to the CSF contact line and does not act here), the mode-2 drop on
# the 3D drop with the shipped settings (jobs/3d/droplet_mode2_shipped.toml: the set's csf-only keys would be
# refused), as the 2D attraction drops run jobs/droplet_mode2_shipped.toml; the targets of the CSF records; the
# sessile drops on a slip wall, as the 2D wetting records (cases.ATTRACTION_WETTING)
CASES["droplet_oscillation_3d"].append(
    Case("droplet_oscillation_3d[model=attraction,R/l0=10]", "jobs/3d/droplet_mode2_shipped.toml",
         drops.period_quantity(2, 2), lambda c, s, o: drops.drop_records(c, s, o, target=0.05), ATTRACTION_MPH))
CASES["laplace_sphere_3d"].append(Case("laplace_sphere_3d[model=attraction]", "jobs/3d/laplace_sphere.toml",
                                       "Laplace pressure jump (Pa)", laplace_sphere_3d, ATTRACTION_MPH))
CASES["sessile_drop_3d"] += [Case(f"sessile_drop_3d[theta0={theta},model=attraction]", "jobs/3d/sessile_drop.toml",
                                  "equilibrium contact angle (deg)", sessile_drop_3d,
                                  {**ATTRACTION_WETTING, "wetting.contact_angle": float(theta)})
                             for theta in (60, 120)]


def main(argv=None):
    """``python -m mpsmpi.harness.validate3d [--np N] [--only CASE ...]``: the 3D cases only,
    merged into make validate's summary (as ``--only`` every 3D case: the 2D records stay)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--only" not in argv:
        argv += ["--only", *CASES]
    return cases.main(CASES, OUT, argv, prog="python -m mpsmpi.harness.validate3d",
                      description="run the 3D validation scenes and compare them with their references")


if __name__ == "__main__":
    sys.exit(main())
