"""``make validate``: run every validation scene and compare with its reference.

Writes ``results/validation/summary.json``, a JSON list of records with the
keys ``case, quantity, reference, measured, error, target, passed, l0,
particles, ranks, steps, wall_s`` (``error`` relative, or absolute degrees for
angles; ``target``/``passed`` are null for quantities that are only
reported), and prints the same as a table.

The 2D cases are declared here (``CASES_2D``, a list of
:class:`~mpsmpi.harness.cases.Case` per group), the 3D ones in
:mod:`.validate3d`; :func:`mpsmpi.harness.cases.run_case` runs each.
``python -m mpsmpi.harness.validate --np N --only GROUP ...`` runs some groups.
"""
from __future__ import annotations

import math
import sys
from functools import partial

import numpy as np

from . import cases, drops
from .cases import ATTRACTION_MPH, ATTRACTION_WETTING, OUT, SURFACE_MODELS, Case
from .records import G, period_record, record, run_info, still_tank_records
from .validate3d import CASES as CASES_3D  # the 3D cases (issue 7, docs/journal/3d.md)


# ---------------------------------------------------------------------------- measures


def dam_break(case, sc, out):
    """Surge front vs Martin & Moyce (1952) on their normalised clock, per series.

    The front is that of the fluid body in each output frame
    (:func:`analysis.dam_break.body_front`: foremost particle of the largest
    connected body + l0/2; drops thrown ahead are not the surge front); the
    records are :func:`analysis.dam_break.martin_moyce_records` (the simulated T
    shifted so that Z = 1.44 falls on each series' T there; issue 23), and, reported,
    :func:`analysis.dam_break.table2_records` (the run against the spread of Table 2's runs)."""
    from analysis.dam_break import front_series, martin_moyce_records, table2_records
    from ..output import open_frames

    a, x0 = sc.fluids[0].hi[0] - sc.fluids[0].lo[0], sc.fluids[0].lo[0]
    t, front = front_series(open_frames(out), sc.l0)
    info = run_info(out)
    return (martin_moyce_records(case, t, front, a, G, x0, record, info)
            + table2_records(case, t, front, a, G, x0, record, info))


def dam_break_lobovsky(case, sc, out, H_mm):
    """Front speed and impact-wall peak pressures vs Lobovsky et al. (2014)
    (:func:`analysis.dam_break.lobovsky_records`)."""
    from analysis.dam_break import lobovsky_records

    return lobovsky_records(case, sc, out, H_mm, G, record, run_info(out))


# The ensemble of issue 23's peak record: the scene's nu times (1 + d). A 0.1-0.2 % change of nu is what
# 0.05-0.1 K of the water's temperature makes (nu falls about 2 % per K near 25 C), far below what the front or
# a hydrostatic pressure can feel, yet it changes the bits of every step, and the impact's peaks move between such
# runs as much as the experiment's band is wide (journal/dam_break.md "Lobovsky's gate" 4). The first entry is
# the case's own run. A nudge of nu rather than a jitter of the start: it needs no new scene option and keeps
# the start the lattice every other record runs from.
LOBOVSKY_NU_NUDGES = (0.0, -0.002, -0.001, 0.001, 0.002)
LOBOVSKY_600 = "jobs/dam_break_lobovsky_gate.toml"


def dam_break_lobovsky_ensemble(case, sc, out, H_mm, scene, overrides=None, nudges=LOBOVSKY_NU_NUDGES):
    """:func:`dam_break_lobovsky`'s records of the case's run, its single-run peak count
    reported only, then the peak P* judged on the median of ``len(nudges)`` runs
    (:func:`analysis.dam_break.ensemble_peak_records`): the case's run and the same scene on
    as many ranks with nu times (1 + d) for the other nudges d, into ``*_nu<factor>.h5``.
    As Lobovsky et al. report the median of 100 runs, a run's peak being one draw. The
    ensemble records carry the steps and wall time summed over the runs (their cost); every
    run's peaks, front speed, steps and wall time are in the count record's ``runs``. A
    failed run is one failed record of the ensemble beside the first run's records."""
    from analysis.dam_break import ensemble_peak_records, lobovsky_records, lobovsky_run_peaks, lobovsky_run_speed
    from .records import failed_record

    if not nudges or nudges[0] != 0.0:
        raise ValueError("the first nudge is the case's own run (0)")
    info = run_info(out)
    recs = lobovsky_records(case, sc, out, H_mm, G, record, info, judge_peaks=False)
    nu0 = sc.viscosity.nu
    quantity = f"sensors whose peak P*, median of {len(nudges)} runs, is inside the 2.5-97.5 % band"
    runs, sensors = [], None
    for d in nudges:
        path = out if d == 0.0 else out.with_name(f"{out.stem}_nu{1.0 + d:.4f}.h5")
        if d != 0.0:
            print(f"  {case}: running {scene} with nu x {1.0 + d:.4f}", flush=True)
            over = {**(overrides or {}), "viscosity.nu": nu0 * (1 + d)}
            rc, _, err = cases.run_scene(scene, path, info["ranks"], over, extra=["--overwrite"])
            if rc:
                return recs + [failed_record(case, quantity, err)]
        sensors, peaks = lobovsky_run_peaks(sc, path, H_mm, G)
        ri = run_info(path)
        runs.append({"label": f"nu x {1.0 + d:.4f}", "nu": nu0 * (1 + d), "peaks": [p[0] for p in peaks],
                     "t_star_peak": [p[2] for p in peaks], "speed": lobovsky_run_speed(sc, path, G),
                     "steps": ri["steps"], "wall_s": ri["wall_s"]})
    total = dict(info, steps=sum(r["steps"] for r in runs), wall_s=float(sum(r["wall_s"] for r in runs)))
    tau_ms = sc.l0 / math.sqrt(G * (sc.fluids[0].hi[-1] - sc.fluids[0].lo[-1])) * 1e3
    how = f" (nu x {1 + min(nudges):.3f} ... {1 + max(nudges):.3f}), l0-face mean, {tau_ms:.1f} ms average"
    ens = ensemble_peak_records(case, sensors, runs, record, total, how=how)
    ens[-1]["note"] = (f"the median over {len(runs)} runs, nu x (1 + d) for d in {list(nudges)}; steps and wall_s "
                       f"summed over the runs ({total['wall_s']:.0f} s wall on {info['ranks']} ranks)")
    return recs + ens


def droplet_oscillation(case, sc, out):
    """Mode-2 period (3 %) and damping vs Lamb (2D), and the mirror error after 2 periods."""
    from analysis.oscillation import damped_period, fit_damped_oscillation, lamb_period_2d, viscous_damping_2d
    from analysis.symmetry import mirror_error
    from ..output import open_diagnostics, open_frames

    R = sc.fluids[0].semi_axes[0]
    T_lamb = lamb_period_2d(sc.surface_tension.sigma, sc.material.density, R)
    damping_ref = viscous_damping_2d(sc.viscosity.nu, R)
    # viscous correction: the damped oscillator's period
    T_ref = damped_period(T_lamb, damping_ref)
    info = run_info(out)
    d = open_diagnostics(out)
    fit = fit_damped_oscillation(d.time.values, d.deformation.values)
    fr = open_frames(out)
    k = int(np.argmin(np.abs(fr.time.values - 2 * T_ref)))
    m = mirror_error(fr.position.values[0], fr.position.values[k], R)
    return [period_record(case, T_ref, fit, info),
            record(case, "amplitude damping rate (1/s), 2n(n-1)nu/R^2", damping_ref, fit["damping"],
                   (fit["damping"] - damping_ref) / damping_ref, None, info),
            record(case, f"mirror error / R at t = {float(fr.time[k]) * 1e3:.2f} ms (~2 periods)", 0.0,
                   m, m, 1e-6 if info["ranks"] == 1 else None, info)]


def square_droplet(case, sc, out):
    """Pressure jump of a square drop relaxed to a circle vs sigma/R, R = L/sqrt(pi) (5 %)."""
    from ..lattice_sums import potential_coefficient, potential_flat_pressure
    from ..output import open_frames

    f0 = sc.fluids[0]
    L = f0.hi[0] - f0.lo[0]
    R = L / math.sqrt(math.pi)
    sigma = sc.surface_tension.sigma
    ref = sigma / R
    fr = open_frames(out)
    jumps, virial = [], []
    st = sc.surface_tension
    cohesive = st.model == "potential" and st.scaling == "plain"
    for k in range(max(0, len(fr.time) - 3), len(fr.time)):
        x = fr.position.values[k]
        c = x.mean(axis=0)
        inner = np.sqrt(((x - c) ** 2).sum(axis=1)) < 0.5 * R
        jumps.append(fr.pressure.values[k][inner].mean())
        if cohesive:
            virial.append(_core_virial_pressure(x, inner, sc))
    p_in = float(np.mean(jumps))
    info = run_info(out)
    if cohesive:
        # the pair forces on every fluid particle need the cohesive pressure p_flat (perfect lattice) on
        # top of the jump; the core's own virial (its actual arrangement) is kept for comparison
        C = potential_coefficient(sigma, sc.l0, st.rs * sc.l0, sc.dim)
        p_flat = potential_flat_pressure(sc.dim, st.rs, C, sc.l0)
        info.update(p_core_Pa=p_in, p_flat_Pa=p_flat, p_core_virial_Pa=float(np.mean(virial)))
        p_in -= p_flat
    return [record(case, "Laplace pressure jump (Pa), inner half radius, last 3 frames", ref, p_in,
                   (p_in - ref) / ref, 0.05, info)]


def _core_virial_pressure(x, inner, sc):
    """Mean pair-force virial pressure (Pa) of the ``inner`` fluid particles of a frame
    (``kernels.potential.potential_virial_pressure``; p_flat on a perfect lattice)."""
    from ..kernels.neighbours import build_neighbour_list
    from ..kernels.potential import potential_virial_pressure
    from ..lattice_sums import potential_coefficient

    st = sc.surface_tension
    rs = st.rs * sc.l0
    pos = np.ascontiguousarray(x, dtype=np.float64)
    n = len(pos)
    ptr, idx = build_neighbour_list(pos, np.arange(n), n, 1.01 * rs)
    coef = np.array([potential_coefficient(st.sigma, sc.l0, rs, sc.dim), 0.0, 0.0])
    out = np.zeros(n)
    potential_virial_pressure(pos, np.zeros(n, np.int8), ptr, idx, sc.l0, rs, coef, inner, out)
    return float(out[inner].mean())


ANGLE_TARGET = 5.0              # deg: the attraction's wetting records (issue 25)
CSF_ANGLE_TARGET = 3.0          # deg: the CSF wetting records (issue 26), last frame and late mean
WETTED_LENGTH_TARGET = 1.0      # l0: the foot against the equilibrium cap of the drop's area (issue 26)
SWING_TARGET = 3.0              # deg: the angle's swing over the run's last fifth (issue 26)


def _wetting_angle_records(case, sc, out, target=ANGLE_TARGET):
    """(records, measure, the records' run info) of one sessile-drop run: the Young-Laplace angle vs theta_0
    (``target`` deg) and the apex angle."""
    from analysis.contact_angles import measure_contact_angle

    # Young-Laplace fit; the circle fits kept (analysis/contact_angles.py)
    m = measure_contact_angle(sc, out)
    info = dict(run_info(out), angle_all_points_deg=m["angle_all_points"],
                angle_circle_lower_deg=m["angle_circle_lower"], angle_late_mean_deg=m["angle_late_mean"],
                angle_late_min_deg=m["angle_late_min"], angle_late_max_deg=m["angle_late_max"],
                n_left_out=m["n_left_out"],
                centroid_height_late_range_l0=m["centroid_height_late_range"] / sc.l0)
    # reported beside it: the whole drop's shape (the fit reads the cap above the line; docs/journal/3d.md,
    # "Sessile drops: the shape")
    return [record(case, "equilibrium contact angle (deg), Young-Laplace fit", sc.wetting.contact_angle,
                   m["angle"], m["angle_error"], target, info),
            record(case, "apex-height angle (deg), Young-Laplace drop", sc.wetting.contact_angle,
                   m["angle_apex"], m["angle_apex"] - sc.wetting.contact_angle, None, info)], m, info


def wetting_spread(case, sc, out):
    """Equilibrium contact angle of a sessile drop vs the prescribed theta_0 (5 deg)."""
    return _wetting_angle_records(case, sc, out)[0]


def _wetting_shape_records(case, sc, m, info):
    """Issue 26's records of a settled CSF drop beside its angle: the late mean's angle (3 deg), the wetted
    length against the equilibrium cap of the drop's area (1 l0; ``analysis.contact_angles``: the first layer
    end to end + l0 against the width, at that layer's height, of the 2D Young-Laplace drop at theta0 and the
    scene's Bond number) and the angle's swing over the last fifth of the run (3 deg)."""
    theta0, l0 = sc.wetting.contact_angle, sc.l0
    return [record(case, "equilibrium contact angle (deg), Young-Laplace fit, late mean", theta0,
                   m["angle_late_mean"], m["angle_late_mean"] - theta0, CSF_ANGLE_TARGET, info),
            record(case, "wetted length (l0) vs the equilibrium Young-Laplace cap of the drop's area",
                   m["wetted_length_cap"] / l0, m["wetted_length"] / l0,
                   (m["wetted_length"] - m["wetted_length_cap"]) / l0, WETTED_LENGTH_TARGET, info),
            record(case, "contact angle swing (deg) over the last fifth of the run, max - min", 0.0,
                   m["angle_late_max"] - m["angle_late_min"], m["angle_late_max"] - m["angle_late_min"],
                   SWING_TARGET, info)]


def receding_drop(case, sc, out):
    """Issue 26's receding line: a drop started at 60 deg on a 120 deg wall (``jobs/receding_drop.toml``): its
    angle (3 deg, last frame and late mean), nothing left on the wall (particles off the drop's connected set,
    target 0) and the shape records of :func:`_wetting_shape_records`."""
    recs, m, info = _wetting_angle_records(case, sc, out, CSF_ANGLE_TARGET)
    return recs + _wetting_shape_records(case, sc, m, info) + [
        record(case, "particles left on the wall (off the drop's connected set)", 0.0, m["n_left_out"],
               m["n_left_out"], 0, info)]


DT_HALVED_TARGET = 1.0   # deg: halving dt_max moves no angle by more than this (issue 26)


def wetting_spread_dt_halved(case, sc, out, scene, overrides):
    """The angle records of the run, then the same scene again with dt_max = dt/2
    (dt = t_end / steps of the first run, on as many ranks) into ``*_dt2.h5``:
    the change of the angle (last frame and late mean) against 1 deg (issue 26).
    A failed second run is one failed dt/2 record, beside the first run's."""
    from analysis.contact_angles import measure_contact_angle

    from ..scene import load_scene
    from .records import failed_record

    recs, m, info = _wetting_angle_records(case, sc, out, CSF_ANGLE_TARGET)
    recs += _wetting_shape_records(case, sc, m, info)
    dt = sc.time.t_end / info["steps"]
    over2 = {**overrides, "time.dt_max": 0.5 * dt}
    out2 = out.with_name(out.stem + "_dt2.h5")
    print(f"  {case}: running {scene} at dt_max = {0.5 * dt:.4g} s (dt/2)", flush=True)
    rc, _, err = cases.run_scene(scene, out2, info["ranks"], over2, extra=["--overwrite"])
    quantity = "contact angle change (deg) when dt_max is halved: dt/2 - dt, last frame"
    if rc:
        return recs + [failed_record(case, quantity, err)]
    sc2 = load_scene(scene, over2)
    try:
        m2 = measure_contact_angle(sc2, out2)
    except ValueError as e:
        return recs + [failed_record(case, quantity, str(e))]
    info2 = dict(run_info(out2), dt_s=dt, angle_dt_deg=m["angle"], angle_dt2_deg=m2["angle"],
                 angle_late_mean_dt_deg=m["angle_late_mean"], angle_late_mean_dt2_deg=m2["angle_late_mean"],
                 n_left_out_dt2=m2["n_left_out"])
    return recs + [
        record(case, quantity, m["angle"], m2["angle"], m2["angle"] - m["angle"], DT_HALVED_TARGET, info2),
        record(case, "contact angle change (deg) when dt_max is halved: dt/2 - dt, late mean", m["angle_late_mean"],
               m2["angle_late_mean"], m2["angle_late_mean"] - m["angle_late_mean"], DT_HALVED_TARGET, info2)]


# the 10 deg drop's equilibrium foot (7.8 mm, the Young-Laplace cap of its area) is longer than the scene's
# 5.6 mm floor: its case runs on a 9.6 mm floor in a 10 mm wide domain (the rest of the scene unchanged)
WIDE_FLOOR = {"domain.lo": [-5.0e-3, -0.5e-3], "domain.hi": [5.0e-3, 2.5e-3],
              "wall[0].lo": [-4.8e-3, 0.0], "wall[0].hi": [4.8e-3, 2.0e-3]}


def _wetting_case(model, theta):
    """A wetting_spread case; the CSF ones also carry the dt/2 records and issue 26's shape records."""
    over = {"surface_tension.model": model, "wetting.contact_angle": float(theta), **(WIDE_FLOOR if theta < 30 else {})}
    scene = "jobs/wetting_spread.toml"
    measure = (partial(wetting_spread_dt_halved, scene=scene, overrides=over) if model == "csf"
               else wetting_spread)
    return Case(f"wetting_spread[theta0={theta},model={model}]", scene, "equilibrium contact angle (deg)", measure,
                over)


# ---------------------------------------------------------------------------- the 2D cases

# the SPEC's water drop (nu = 1e-6; the scene's 1e-5 keeps the default CSF stable) with the free-drop
# stabilisers: the corrected surface gradient and the velocity filter (docs/journal/stability.md 10.4)
WATER_DROP = (("csf,nu=1e-6,stabilised", {"surface_tension.model": "csf", "viscosity.nu": 1e-6,
                                          "pressure.surface_gradient": "corrected",
                                          "velocity_filter.fraction": 0.1}),)

CASES_2D = {
    # bottom pressure of a settled tank vs rho g H, averaged over the last 0.2 s (5 %)
    "hydrostatic": [Case("hydrostatic", "jobs/hydrostatic.toml", "bottom pressure",
                         partial(still_tank_records, window=0.2))],
    # the front on M&M's clock at l0 = a/50, where its speed has converged (dam_break_cost study:
    # dZ/dT 1.186 / 1.244 / 1.240 at a/25 / a/50 / a/71); the scene's own a/25 keeps `make run` quick
    "dam_break": [Case("dam_break", "jobs/dam_break.toml", "front position", dam_break, {"l0": 0.002})],
    "droplet_oscillation": [Case(f"droplet_oscillation[model={label}]", "jobs/droplet_oscillation.toml",
                                 "mode-2 period (s)", droplet_oscillation, over)
                            for label, over in SURFACE_MODELS + WATER_DROP]
    # issue 24: the small-amplitude drops per mode and resolution, and at dt/2 (mpsmpi.harness.drops)
    + drops.OSCILLATION_CASES,
    "square_droplet": [Case(f"square_droplet[model={label}]", "jobs/square_droplet.toml",
                            "Laplace pressure jump (Pa)", square_droplet, over) for label, over in SURFACE_MODELS],
    # issue 26's seven CSF angles (10 and 170 deg too), the potential model's five
    "wetting_spread": [_wetting_case("csf", theta) for theta in (10, 30, 60, 90, 120, 150, 170)]
    + [_wetting_case("potential", theta) for theta in (30, 60, 90, 120, 150)],
    # issue 26: the receding line (a 60 deg drop on a 120 deg wall)
    "receding_drop": [Case("receding_drop[model=csf]", "jobs/receding_drop.toml", "contact angle (deg)",
                           receding_drop)],
    # the tank as the experiment was made: the gate lifted at its measured median speed (docs/journal/dam_break.md
    # "Lobovsky's gate"); the instantaneous-release scenes jobs/dam_break_lobovsky.toml / _h300.toml stay for
    # comparison. At 600 mm the peaks are judged on the median of the nudged runs ("The ensemble peak record")
    "dam_break_lobovsky": [Case("dam_break_lobovsky[H=600mm]", LOBOVSKY_600, "mean front speed v / sqrt(g H)",
                                partial(dam_break_lobovsky_ensemble, H_mm=600, scene=LOBOVSKY_600)),
                           Case("dam_break_lobovsky[H=300mm]", "jobs/dam_break_lobovsky_h300_gate.toml",
                                "mean front speed v / sqrt(g H)", partial(dam_break_lobovsky, H_mm=300))],
}

# ---------------------------------------------------------------------------- issue 25: attraction + MPH
# (a block of its own: other sessions add cases above)

# the configuration of every attraction record, 2D and 3D: cases.ATTRACTION_MPH (its reasons there)


def attraction_square_droplet(case, sc, out):
    """``square_droplet``'s record (the pressure field's core mean vs sigma/R), with the virial pressure of the
    MPH pair forces in the same core and frames beside it (``analysis.mph.core_virial_pressure``)."""
    from analysis.mph import core_virial_pressure
    from ..output import open_frames

    recs = square_droplet(case, sc, out)
    fr = open_frames(out)
    R = (sc.fluids[0].hi[0] - sc.fluids[0].lo[0]) / math.sqrt(math.pi)
    frames = range(max(0, len(fr.time) - 3), len(fr.time))
    virial = [core_virial_pressure(fr.position.values[k], fr.pressure.values[k], 0.5 * R, sc.l0, sc.dim)
              for k in frames]
    recs[0].update(p_core_virial_Pa=float(np.mean(virial)))
    return recs


CASES_2D["square_droplet"].append(Case("square_droplet[model=attraction]", "jobs/square_droplet.toml",
                                       "Laplace pressure jump (Pa)", attraction_square_droplet, ATTRACTION_MPH))
# the small-amplitude drop of issue 24's records (relative amplitude <= 3 %): on the shipped 8.7 % drop the
# moment form reads +1.9 / +0.1 %, at 3.1 % -3.5 / -4.6 % (journal/attraction.md sections 7, 8)
# (the _shipped scene: jobs/droplet_mode2.toml as it was before it took the csf-only converging set)
CASES_2D["droplet_oscillation"].append(Case("droplet_oscillation[model=attraction,mode=2,R/l0=20]",
                                            "jobs/droplet_mode2_shipped.toml", "mode-2 period (s)",
                                            lambda c, s, o: drops.drop_records(c, s, o, target=0.03),
                                            ATTRACTION_MPH))
# R/l0 = 40 of issue 25's table (target 1.5 %): the same drop at l0 = R/40 (10095 steps)
CASES_2D["droplet_oscillation"].append(Case("droplet_oscillation[model=attraction,mode=2,R/l0=40]",
                                            "jobs/droplet_mode2_shipped.toml", "mode-2 period (s)",
                                            lambda c, s, o: drops.drop_records(c, s, o, target=0.015),
                                            {**ATTRACTION_MPH, "l0": drops.DROP_RADIUS / 40}))
# mode 3 of issue 25's table (target 5 %) on issue 24's mode-3 scene
CASES_2D["droplet_oscillation"].append(Case("droplet_oscillation[model=attraction,mode=3,R/l0=20]",
                                            "jobs/droplet_mode3_shipped.toml", "mode-3 period (s)",
                                            lambda c, s, o: drops.drop_records(c, s, o, target=0.05),
                                            ATTRACTION_MPH))
# the wetting records of issue 25's table (+-5 deg) on the CSF cases' sessile drop (jobs/wetting_spread.toml,
# R/l0 = 20 on the floor, gravity, nu = 1e-4): the wetting weight of the liquid-solid pairs in n_a follows
# from theta0 (effects.attraction.wetting_weight); the scene's line_friction is the CSF contact line's and
# does not act here; the wall is a slip wall (cases.ATTRACTION_WETTING: its no-slip viscous term pinned the
# advancing lines, journal/attraction.md 11.3)
CASES_2D["wetting_spread"] += [
    Case(f"wetting_spread[theta0={theta},model=attraction]", "jobs/wetting_spread.toml",
         "equilibrium contact angle (deg)", wetting_spread, {**ATTRACTION_WETTING, "wetting.contact_angle": float(theta)})
    for theta in (30, 60, 90, 120, 150)]
# two touching drops merging (5 %): merging_drops.toml's geometry in a scene without its CSF-only keys (the
# group itself is issue 24's, drops.GROUPS_2D: the case joins it below)
ATTRACTION_MERGING = Case("merging_drops[model=attraction]", "jobs/merging_drops_attraction.toml",
                          "merged core pressure (Pa)", drops.merging_records, ATTRACTION_MPH)

# every case of make validate, the 2D ones first (issue 24's other drops after them)
CASES = {**CASES_2D, **drops.GROUPS_2D, **CASES_3D}
CASES["merging_drops"] = CASES["merging_drops"] + [ATTRACTION_MERGING]


def main(argv=None):
    return cases.main(CASES, OUT, argv, prog="python -m mpsmpi.harness.validate",
                      description=__doc__.splitlines()[0], derived=drops.DERIVED)


if __name__ == "__main__":
    sys.exit(main())
