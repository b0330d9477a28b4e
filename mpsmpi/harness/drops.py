"""The free-drop records of issue 24 (surface tension that converges).

Every case runs its scene file on a drop started with a small deformation
(relative amplitude eps <= 3 %, so that the nonlinear period shift stays below
0.5 %): ``jobs/droplet_mode2.toml``, ``jobs/droplet_mode3.toml`` and
``jobs/droplet_equal_oh.toml`` and ``jobs/3d/droplet_mode2.toml`` (these four
declare the converging set of docs/journal/convergence.md 7.5 and
``viscosity.form = "central"``; the code defaults are not changed),
``jobs/water_drop.toml`` and ``jobs/merging_drops.toml``.

* :func:`drop_records`: the mode-n period of a damped-cosine fit
  (:func:`analysis.oscillation.fit_damped_oscillation`) over the first 2 and
  over the first 3 reference periods, each against :func:`drop_reference`'s
  period (2D: the exact linear mode of a viscous cylinder,
  :mod:`analysis.viscous_cylinder`, of the area radius R_A = l0 (N/pi)^(1/2)
  of the N fluid particles the run starts with; 3D: the exact linear mode of
  a viscous sphere, :mod:`analysis.viscous_sphere`, of the volume radius
  R_V = l0 (3N/(4 pi))^(1/3)), with the error against Lamb's at the
  scene's R (``error_vs_lamb``), both radii and the reference's name
  (``reference_name``) in each record, the initial relative
  amplitude (<= 3 %) and the amplitude damping against Lamb's 2 n (n-1) nu / R^2
  (2D) or (n-1)(2n+1) nu / R^2 (3D);
* :func:`water_drop_records`: the same over 20 periods at nu = 1e-6, the
  period records passed only with no particle lost and kinetic + surface
  energy not growing after the first period;
* :func:`merging_records`: the core pressure of two merged drops against
  sigma / (sqrt 2 R);
* derived records (computed from the summary's records after every run,
  :func:`mpsmpi.harness.cases.replace_derived`): the fitted order of
  convergence over R/l0 = 10, 20, 40 (:func:`convergence_records`), the period
  change at half the time step (:func:`dt_half_records`) and the period error
  of an equal-Ohnesorge twin (:func:`equal_oh_records`).
"""
from __future__ import annotations

import math

import numpy as np

from .cases import Case
from .records import failed_record, period_record, record, run_info

AMPLITUDE_MAX = 0.03        # the largest initial relative amplitude
FIT_PERIODS = (2, 3)        # every period record: the fit over the first 2 and over the first 3 periods
MODEL = "csf"
# the period targets per resolution R/l0 (mode 2) and its damping tolerance (R/l0 = 20)
PERIOD_TARGETS = {10: 0.08, 20: 0.03, 40: 0.01}
DAMPING_TARGET = 0.15
DT_SHIFT_TARGET = 0.005     # halving dt moves the period by at most this (relative)
EQUAL_OH_TARGET = 0.005     # equal Ohnesorge number: period errors within this of each other
DROP_RADIUS = 1.0e-3        # m, the R of jobs/droplet_mode2.toml and jobs/droplet_mode3.toml
# half the time step of the R/l0 = 20 drop, where the capillary limit binds:
# 0.5 x 0.5 sqrt(rho l0^3 / (2 pi sigma)) = 0.5 x 8.27 us (tests/test_validation.py checks it)
DT_HALF = 4.13e-6


def oscillation_case(mode, resolution, extra=""):
    """The record ``case`` of the issue-24 drop of ``mode`` at R/l0 = ``resolution``."""
    return f"droplet_oscillation[model={MODEL},mode={mode},R/l0={resolution}{extra}]"


def period_quantity(mode, periods):
    """The ``quantity`` of a period record fitted over the first ``periods`` periods."""
    return f"mode-{mode} period (s), fit over the first {periods} periods"


CONVERGENCE_CASE = f"droplet_convergence[model={MODEL}]"
DT_HALF_CASE = oscillation_case(2, 20, ",dt_max=half")
EQUAL_OH_CASE = f"droplet_equal_oh[model={MODEL},mode=2,R/l0=20]"
BASE_CASE = oscillation_case(2, 20)


# ---------------------------------------------------------------------------- measures


def lamb_reference(sc):
    """(T, gamma): Lamb's mode-n period of the scene's drop with the viscous correction
    T = 2 pi / sqrt(omega0^2 - gamma^2) (s), and the amplitude decay gamma (1/s) of the
    irrotational flow: 2 n (n-1) nu / R^2 in 2D, (n-1)(2n+1) nu / R^2 in 3D (Lamb,
    Hydrodynamics, 1932: the low-viscosity limit)."""
    from analysis.oscillation import (damped_period, lamb_period_2d, lamb_period_3d, viscous_damping_2d,
                                      viscous_damping_3d)

    f0 = sc.fluids[0]
    R = nominal_radius(sc)
    n = f0.velocity_field.mode
    lamb, visc = (lamb_period_2d, viscous_damping_2d) if sc.dim == 2 else (lamb_period_3d, viscous_damping_3d)
    gamma = visc(sc.viscosity.nu, R, n) if sc.viscosity is not None else 0.0
    return damped_period(lamb(sc.surface_tension.sigma, sc.material.density, R, n), gamma), gamma


EXACT_2D = ("exact linear mode of a viscous cylinder (analysis.viscous_cylinder) at the area radius "
            "R_A = l0 (N/pi)^(1/2) of the run's N fluid particles at t = 0")
EXACT_3D = ("exact linear mode of a viscous sphere (analysis.viscous_sphere) at the volume radius "
            "R_V = l0 (3N/(4 pi))^(1/3) of the run's N fluid particles at t = 0")
LAMB = "Lamb with the viscous correction"


def period_reference_name(sc):
    """The name of the period reference of :func:`drop_reference` for the scene ``sc``."""
    if sc.viscosity is None:
        return LAMB
    return EXACT_2D if sc.dim == 2 else EXACT_3D


def nominal_radius(sc):
    """R (m): the scene's drop radius, the mean of the first fluid's semi-axes."""
    return float(np.mean(sc.fluids[0].semi_axes))


def area_radius(sc, out):
    """R_A = l0 (N/pi)^(1/2) (m): the radius of the disc of the drop the run holds.

    N is the count of fluid particles in the run file ``out``'s first frame (t = 0,
    finite positions); each carries the area l0^2, so the drop's mass is
    N rho l0^2 = rho pi R_A^2. The lattice disc cut by the scene's circle of radius R
    holds N l0^2 != pi R^2 by up to about 1 % near R/l0 = 20
    (docs/journal/convergence.md 10.4), a period shift of 3/4 of that through
    T ~ R^(3/2). 2D, one drop per scene (the drops of this module)."""
    return sc.l0 * math.sqrt(start_count(out) / math.pi)


def start_count(out):
    """N: the fluid particles (finite positions) in the run file ``out``'s first frame, at t = 0."""
    from ..output import open_frames

    fr = open_frames(out, frames=slice(0, 1))
    if fr.time.size == 0 or fr.time.values[0] != 0.0:
        raise ValueError(f"{out}: no frame at t = 0 to count the drop's particles")
    return int(np.isfinite(fr.position.values[0]).all(axis=1).sum())


def volume_radius(sc, out):
    """R_V = l0 (3 N / (4 pi))^(1/3) (m): the radius of the ball of the drop the run holds
    (3D, :func:`area_radius`'s analogue: N l0^3 = 4/3 pi R_V^3). The lattice ball of the 3D
    drop at R/l0 = 10 holds N = 4224, 1.0084 times 4/3 pi R^3: R_V = 1.0028 R, a period
    0.42 % longer through T ~ R^(3/2)."""
    return sc.l0 * (3.0 * start_count(out) / (4.0 * math.pi)) ** (1.0 / 3.0)


def reference_radius(sc, out=None):
    """The radius (m) :func:`drop_reference`'s period is of: with a run file ``out``, R_A
    (:func:`area_radius`) for the 2D viscous reference and R_V (:func:`volume_radius`) for the
    3D one; else the scene's R."""
    name = period_reference_name(sc)
    if out is not None and name == EXACT_2D:
        return area_radius(sc, out)
    if out is not None and name == EXACT_3D:
        return volume_radius(sc, out)
    return nominal_radius(sc)


def drop_reference(sc, out=None):
    """(T_ref, gamma_ref): the period (s) the records read the drop against, and the
    damping (1/s) of the issue's target.

    T_ref in 2D (with viscosity) is the period 2 pi / omega of the exact linear mode of
    a free viscous cylinder (:func:`analysis.viscous_cylinder.viscous_cylinder_mode`:
    the linearised Navier-Stokes problem the viscous simulation solves, of which
    Lamb's result is the nu -> 0 limit; at the drops' Oh = 0.037 it is 0.43 % (mode 2)
    / 0.82 % (mode 3) longer than Lamb's) of the radius :func:`reference_radius`: the
    area radius R_A of the drop the run file ``out`` holds at t = 0, so that the record
    measures the solver rather than how the lattice disc meets the circle (without
    ``out``, e.g. a scene's planned time scales, the scene's R). In 3D (with viscosity)
    it is the exact linear mode of a free viscous sphere
    (:func:`analysis.viscous_sphere.viscous_sphere_mode`; at the 3D drop's Oh = 0.037,
    0.47 % longer than Lamb's with the viscous correction) of the volume radius R_V of
    the run's drop (:func:`volume_radius`; the scene's R without ``out``). Without
    viscosity it is Lamb's at the scene's R
    (:func:`lamb_reference`). gamma_ref is Lamb's 2 n (n-1) nu / R^2 (2D) or
    (n-1)(2n+1) nu / R^2 (3D) at the scene's R in every case, the issue's damping
    target."""
    from analysis.viscous_cylinder import viscous_cylinder_mode
    from analysis.viscous_sphere import viscous_sphere_mode

    T_lamb, gamma = lamb_reference(sc)
    name = period_reference_name(sc)
    if name == LAMB:
        return T_lamb, gamma
    exact_mode = viscous_cylinder_mode if name == EXACT_2D else viscous_sphere_mode
    _, T_exact = exact_mode(sc.surface_tension.sigma, sc.material.density, reference_radius(sc, out),
                            sc.viscosity.nu, sc.fluids[0].velocity_field.mode)
    return T_exact, gamma


def drop_signal(sc, out):
    """(t, y) of the drop's mode: the per-step ``deformation`` diagnostic for mode 2 on
    the x axis, else (2D) the frames' :func:`analysis.oscillation.harmonic_moment` about
    the mode's own axis (``velocity_field.angle``: a turned mode's x-axis deformation
    would also read the drift of its axis)."""
    from analysis.oscillation import harmonic_moment
    from ..output import open_diagnostics, open_frames

    vf = sc.fluids[0].velocity_field
    if vf.mode == 2 and vf.angle == 0.0:
        d = open_diagnostics(out)
        return d.time.values, d.deformation.values
    if sc.dim != 2:
        raise ValueError(f"no signal for mode {vf.mode} in 3D")
    fr = open_frames(out)
    alpha = math.radians(vf.angle)
    return fr.time.values, np.array([harmonic_moment(fr.position.values[k], vf.mode, alpha)
                                     for k in range(len(fr.time))])


def windowed_fits(t, y, T_ref, periods):
    """{k: the damped-cosine fit over t <= k T_ref, or the ValueError's text} for k in ``periods``."""
    from analysis.oscillation import fit_damped_oscillation

    fits = {}
    for k in periods:
        inside = t <= k * T_ref * (1 + 1e-9)
        try:
            fits[k] = fit_damped_oscillation(t[inside], y[inside])
        except ValueError as e:
            fits[k] = f"fit over {k} periods: {e}"
    return fits


def drop_records(case, sc, out, *, target, damping_target=None, periods=FIT_PERIODS):
    """Period records of the fits over the first ``periods`` reference periods
    (``target`` relative, :func:`mpsmpi.harness.records.period_record`) against
    :func:`drop_reference`'s period (2D: the exact viscous mode at the area radius
    R_A of the run's drop), each with its ``reference_name``, Lamb's period at the
    scene's R ``lamb_period_s`` and the error against it ``error_vs_lamb``, the
    scene's R ``nominal_radius_m`` and R_A ``area_radius_m`` (2D) or R_V
    ``volume_radius_m`` (3D, with viscosity), the
    initial relative amplitude eps of the first fit (<= 3 %; the fit's amplitude
    at t = 0 through :func:`analysis.oscillation.relative_amplitude`) and the
    damping of the last fit (``damping_target`` relative, or only reported)."""
    from analysis.oscillation import relative_amplitude

    n = sc.fluids[0].velocity_field.mode
    T_ref, gamma_ref = drop_reference(sc, out)
    T_lamb, _ = lamb_reference(sc)
    radii = {"nominal_radius_m": nominal_radius(sc)}
    if sc.dim == 2:
        radii["area_radius_m"] = area_radius(sc, out)
    elif period_reference_name(sc) == EXACT_3D:
        radii["volume_radius_m"] = volume_radius(sc, out)
    info = run_info(out)
    fits = windowed_fits(*drop_signal(sc, out), T_ref, periods)
    recs = []
    for k, fit in fits.items():
        q = period_quantity(n, k)
        if isinstance(fit, str):
            recs.append(failed_record(case, q, fit))
            continue
        rec = period_record(case, T_ref, fit, info, target, q)
        # the reference judged against, and Lamb's low-viscosity limit at the scene's R beside it
        # (the original yardstick)
        rec.update(reference_name=period_reference_name(sc), lamb_period_s=T_lamb,
                   error_vs_lamb=(fit["period"] - T_lamb) / T_lamb, **radii)
        recs.append(rec)
    first, last = fits[periods[0]], fits[periods[-1]]
    q_amp = f"initial relative amplitude eps, r = R (1 + eps Y_{n}), fit over {periods[0]} periods"
    if isinstance(first, str):
        recs.append(failed_record(case, q_amp, first))
    else:
        eps = relative_amplitude(abs(first["amplitude"]), n, sc.dim)
        recs.append(record(case, q_amp, 0.0, eps, eps, AMPLITUDE_MAX, info))
    q_damp = (f"amplitude damping rate (1/s), {'2n(n-1)' if sc.dim == 2 else '(n-1)(2n+1)'}nu/R^2, "
              f"fit over {periods[-1]} periods")
    if isinstance(last, str):
        recs.append(failed_record(case, q_damp, last))
    else:
        recs.append(record(case, q_damp, gamma_ref, last["damping"], (last["damping"] - gamma_ref) / gamma_ref,
                           damping_target, info))
        if not 0.5 * gamma_ref <= last["damping"] <= 2 * gamma_ref:
            # the period is judged whatever the damping; the note says that the fitted signal is not
            # the clean damped mode (R/l0 = 10 of 2026-12-24: a deformation that never swings below 0)
            for r in recs:
                if " period (s)" in r["quantity"]:
                    r["note"] = (f"fitted damping {last['damping']:.3g} 1/s against {gamma_ref:.3g}: the signal "
                                 f"is not the clean damped mode, the period is a fit to it")
    return recs


def lost_particles(sc, fr):
    """Most fluid particles, over the frames ``fr``, that are NaN, outside the domain or
    off the largest body (:func:`mpsmpi.harness.stress.count_escaped`)."""
    from .stress import count_escaped

    x = fr.position.values
    return max(count_escaped(x[k], sc.l0, sc.domain_lo, sc.domain_hi) for k in range(len(x)))


def require(recs, ok, why):
    """Mark the period records of ``recs`` failed with ``why`` unless ``ok``."""
    if not ok:
        for r in recs:
            if " period (s)" in r["quantity"]:
                r["passed"] = False
                r["reason"] = "; ".join(filter(None, (r.get("reason"), why)))
    return recs


def water_drop_records(case, sc, out):
    """The water drop's period records (3 %) over the first 2, 3 and 20 periods,
    passed only if no particle is lost and kinetic + surface energy does not grow
    after the first period (the period-mean growth of
    :func:`mpsmpi.harness.stress.energy_growth` <= ``stress.ENERGY_TOL``)."""
    from .stress import ENERGY_TOL, energy_growth, frame_energy
    from ..output import open_frames

    T_ref, _ = drop_reference(sc, out)
    recs = drop_records(case, sc, out, target=0.03, periods=(2, 3, 20))
    fr = open_frames(out)
    info = run_info(out)
    lost = lost_particles(sc, fr)
    growth = energy_growth(*frame_energy(fr, sc), T_ref, T_ref)
    recs.append(record(case, "particles lost (NaN, out of the domain or off the drop), most over the frames",
                       0.0, lost, lost, 0, info))
    if growth is None:
        recs.append(failed_record(case, "kinetic + surface energy growth after period 1 (period mean)",
                                  "no frames after the first period"))
    else:
        recs.append(record(case, "kinetic + surface energy growth after period 1 (period mean)", 0.0, growth,
                           growth, ENERGY_TOL, info))
    why = []
    if lost:
        why.append(f"{lost} particles lost")
    if growth is None or growth > ENERGY_TOL:
        why.append(f"energy grows after period 1 ({growth if growth is not None else math.nan:.3g} > "
                   f"{ENERGY_TOL:g})")
    return require(recs, not why, "; ".join(why))


def merged_radius(sc):
    """Radius (m) of the one drop with the area (2D) or volume (3D) of the scene's drops."""
    return sum(float(np.mean(f.semi_axes)) ** sc.dim for f in sc.fluids) ** (1.0 / sc.dim)


def merging_records(case, sc, out, window=6.0e-3, target=0.05):
    """Core pressure of the merged drop (mean over the particles within half its
    radius of the centroid, averaged over the frames of the last ``window`` s)
    vs the Laplace jump sigma / R_m (2D; R_m = sqrt 2 R for two equal drops),
    ``target`` relative, passed only if no particle is lost."""
    from ..output import open_frames

    fr = open_frames(out)
    R_m = merged_radius(sc)
    ref = sc.surface_tension.sigma / R_m if sc.dim == 2 else 2 * sc.surface_tension.sigma / R_m
    late = np.nonzero(fr.time.values >= fr.time.values[-1] - window - 1e-12)[0]
    core = []
    for k in late:
        x = fr.position.values[k]
        inner = np.linalg.norm(x - x.mean(axis=0), axis=1) < 0.5 * R_m
        core.append(float(fr.pressure.values[k][inner].mean()))
    p = float(np.mean(core))
    info = dict(run_info(out), core_pressure_min_Pa=float(np.min(core)), core_pressure_max_Pa=float(np.max(core)))
    lost = lost_particles(sc, fr)
    rec = record(case, f"merged core pressure (Pa) vs sigma/R_m, R_m = {R_m * 1e3:.4g} mm, last "
                       f"{window * 1e3:g} ms", ref, p, (p - ref) / ref, target, info)
    if lost:
        rec["passed"] = False
        rec["reason"] = f"{lost} particles lost"
    return [rec, record(case, "particles lost (NaN, out of the domain or off the drop), most over the frames",
                        0.0, lost, lost, 0, info)]


# ---------------------------------------------------------------------------- derived records


def convergence_order(resolutions, errors):
    """Least-squares order p of |error| ~ (R/l0)^-p over the given resolutions."""
    x = np.log(np.asarray(resolutions, float))
    y = np.log(np.abs(np.asarray(errors, float)))
    return float(-np.polyfit(x, y, 1)[0])


def find(records, case, quantity):
    """The record of ``case`` and ``quantity`` with a finite error, or None."""
    for r in records:
        if r["case"] == case and r["quantity"] == quantity and math.isfinite(r["error"]):
            return r
    return None


def derived_info(recs, **extra):
    """The run numbers of a record compared over the runs ``recs``: the finest's l0,
    particles and ranks, the summed steps and wall time."""
    fine = min(recs, key=lambda r: r["l0"])
    return {"l0": fine["l0"], "particles": fine["particles"], "ranks": fine["ranks"],
            "steps": int(sum(r["steps"] for r in recs)), "wall_s": float(sum(r["wall_s"] for r in recs)), **extra}


def present(records, case):
    return any(r["case"] == case for r in records)


def convergence_records(records, resolutions=tuple(PERIOD_TARGETS), extra=""):
    """``droplet_convergence[model=csf]`` (``extra`` = ``",angle=45"``: of the turned
    drops): the fitted order p of the mode-2 period error over ``resolutions`` (R/l0),
    per fit window; ``measured`` = p, ``target`` = 1, passed iff p >= 1. Nothing while
    no input run has a record; a failed record naming the missing ones while some have none."""
    if not any(present(records, oscillation_case(2, N, extra)) for N in resolutions):
        return []
    case = CONVERGENCE_CASE[:-1] + extra + "]"
    out = []
    for k in FIT_PERIODS:
        q = f"order p of the mode-2 period error over R/l0 = {', '.join(map(str, resolutions))}, " \
            f"fit over the first {k} periods (passed: p >= 1)"
        found = {N: find(records, oscillation_case(2, N, extra), period_quantity(2, k)) for N in resolutions}
        missing = [N for N, r in found.items() if r is None]
        if missing:
            out.append(failed_record(case, q, "no measured period at R/l0 = "
                                     + ", ".join(map(str, missing))))
            continue
        errors = [found[N]["error"] for N in resolutions]
        p = convergence_order(resolutions, errors)
        rec = record(case, q, 1.0, p, p - 1.0, None,
                     derived_info(list(found.values()), errors=errors, resolutions=list(resolutions)))
        rec.update(target=1.0, passed=bool(p >= 1.0))
        if len({math.copysign(1, e) for e in errors}) > 1:
            rec["note"] = "the error changes sign over the series: p fits |error|, two errors may be crossing"
        out.append(rec)
    return out


def comparison_records(records, case, base_case, what, compare, target):
    """Per fit window, ``compare(base, this)`` -> (reference, measured, error) of the
    mode-2 period records of ``case`` against those of ``base_case``; ``what``
    names the quantity. Nothing while ``case`` has no record."""
    if not present(records, case):
        return []
    out = []
    for k in FIT_PERIODS:
        q = f"{what}, fit over the first {k} periods"
        this, base = find(records, case, period_quantity(2, k)), find(records, base_case, period_quantity(2, k))
        if this is None or base is None:
            out.append(failed_record(case, q, f"no measured period of {case if this is None else base_case}"))
            continue
        ref, measured, error = compare(base, this)
        out.append(record(case, q, ref, measured, error, target,
                          derived_info([this, base], step_ratio=this["steps"] / base["steps"])))
    return out


def dt_half_records(records):
    """The R/l0 = 20 period at dt/2 (time.dt_max = DT_HALF) against the period at
    the shipped dt: relative change <= 0.5 %."""
    return comparison_records(records, DT_HALF_CASE, BASE_CASE,
                              f"mode-2 period change at dt/2 (time.dt_max = {DT_HALF:g} s) vs dt",
                              lambda b, t: (b["measured"], t["measured"], (t["measured"] - b["measured"]) /
                                            b["measured"]), DT_SHIFT_TARGET)


def equal_oh_records(records):
    """The equal-Ohnesorge twin's period error against that of the R/l0 = 20 drop:
    difference (absolute, of the relative errors) <= 0.5 %."""
    return comparison_records(records, EQUAL_OH_CASE, BASE_CASE,
                              f"period error minus that of the equal-Oh drop {BASE_CASE}",
                              lambda b, t: (b["error"], t["error"], t["error"] - b["error"]), EQUAL_OH_TARGET)


def turned_convergence_records(records):
    """``droplet_convergence[model=csf,angle=45]``: :func:`convergence_records` of the turned drops."""
    return convergence_records(records, extra=f",angle={TURNED_ANGLE}")


DERIVED = (convergence_records, turned_convergence_records, dt_half_records, equal_oh_records)


# ---------------------------------------------------------------------------- the cases


def _mode2(N):
    # the damping target is the at R/l0 = 20 only
    return Case(oscillation_case(2, N), "jobs/droplet_mode2.toml", period_quantity(2, 2),
                lambda c, s, o, N=N: drop_records(c, s, o, target=PERIOD_TARGETS[N],
                                                  damping_target=DAMPING_TARGET if N == 20 else None),
                {"l0": DROP_RADIUS / N})


# the same drops with the mode turned off the lattice's axes, at 45 deg (antinodes on the diagonals):
# the aligned mode's nodes fall where the column rule's rows below a column top sit, so the aligned
# records partly measure that alignment (docs/journal/convergence.md 19.2); the turned records hold the
# same targets and have their own order (``droplet_convergence[model=csf,angle=45]``)
TURNED_ANGLE = 45


def _mode2_turned(N):
    return Case(oscillation_case(2, N, f",angle={TURNED_ANGLE}"), "jobs/droplet_mode2.toml", period_quantity(2, 2),
                lambda c, s, o, N=N: drop_records(c, s, o, target=PERIOD_TARGETS[N]),
                {"l0": DROP_RADIUS / N, "fluid[0].velocity_field.angle": float(TURNED_ANGLE)})


OSCILLATION_CASES = [_mode2(N) for N in PERIOD_TARGETS] + [_mode2_turned(N) for N in PERIOD_TARGETS] + [
    Case(oscillation_case(3, 20), "jobs/droplet_mode3.toml", period_quantity(3, 2),
         lambda c, s, o: drop_records(c, s, o, target=0.03)),
    Case(DT_HALF_CASE, "jobs/droplet_mode2.toml", period_quantity(2, 2),
         lambda c, s, o: drop_records(c, s, o, target=0.03), {"time.dt_max": DT_HALF}),
]

GROUPS_2D = {
    "droplet_equal_oh": [Case(EQUAL_OH_CASE, "jobs/droplet_equal_oh.toml", period_quantity(2, 2),
                              lambda c, s, o: drop_records(c, s, o, target=0.03))],
    "water_drop": [Case(f"water_drop[model={MODEL}]", "jobs/water_drop.toml", period_quantity(2, 2),
                        water_drop_records)],
    "merging_drops": [Case(f"merging_drops[model={MODEL}]", "jobs/merging_drops.toml", "merged core pressure (Pa)",
                           merging_records)],
}

# 3D: the same mode-2 records (5 % at R/l0 = 10, 3 % at 20)
CASES_3D = [Case(f"droplet_oscillation_3d[model={MODEL},R/l0={N}]", "jobs/3d/droplet_mode2.toml",
                 period_quantity(2, 2), lambda c, s, o, tgt=tgt: drop_records(c, s, o, target=tgt),
                 {"l0": DROP_RADIUS / N})
            for N, tgt in ((10, 0.05), (20, 0.03))]
