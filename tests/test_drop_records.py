"""Issue 24's free-drop records (mpsmpi.harness.drops): the record builders on
given numbers, the scenes they run, and the refused modes. Fast: no run."""
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mpsmpi.harness import cases, drops
from mpsmpi.scene import load_scene

INFO = {"l0": 5e-5, "particles": 1264, "ranks": 1, "steps": 3000, "wall_s": 100.0}


def period_rec(case, periods, error, T=0.01, **info):
    return {"case": case, "quantity": drops.period_quantity(2, periods), "reference": T, "measured": T * (1 + error),
            "error": error, "target": 0.03, "passed": abs(error) <= 0.03, **dict(INFO, **info)}


def series(errors, periods=drops.FIT_PERIODS):
    return [period_rec(drops.oscillation_case(2, N), k, e, l0=1e-3 / N)
            for N, e in zip((10, 20, 40), errors) for k in periods]


def by_quantity(recs, text):
    (r,) = [r for r in recs if text in r["quantity"]]
    return r


def test_convergence_order_is_the_slope_of_log_error_and_passes_only_from_1():
    assert drops.convergence_order((10, 20, 40), (0.08, 0.02, 0.005)) == pytest.approx(2.0)
    recs = drops.convergence_records(series((0.08, 0.02, 0.005)))
    assert [r["case"] for r in recs] == [drops.CONVERGENCE_CASE] * len(drops.FIT_PERIODS)
    r = by_quantity(recs, "first 3 periods")
    assert (r["measured"], r["target"], r["passed"]) == (pytest.approx(2.0), 1.0, True)
    assert r["l0"] == pytest.approx(2.5e-5) and r["steps"] == 3 * INFO["steps"]
    # the best set of docs/journal/convergence.md: +1.16 / +1.98 / -0.94 % -> p = 0.15, a sign change
    r = by_quantity(drops.convergence_records(series((0.0116, 0.0198, -0.0094))), "first 2 periods")
    assert r["measured"] == pytest.approx(0.15, abs=0.01) and r["passed"] is False and "sign" in r["note"]
    # a little above first order passes, a little below does not
    assert by_quantity(drops.convergence_records(series((0.041, 0.02, 0.0099))), "first 2")["passed"] is True
    assert by_quantity(drops.convergence_records(series((0.04, 0.021, 0.0105))), "first 2")["passed"] is False


def test_convergence_without_a_resolution_fails_naming_it_and_without_any_is_absent():
    recs = drops.convergence_records(series((0.08, 0.02, 0.005))[:4])       # R/l0 = 10 and 20 only
    assert all(r["passed"] is False and "R/l0 = 40" in r["reason"] for r in recs)
    assert drops.convergence_records([period_rec("other[x=1]", 2, 0.01)]) == []
    # a failed run (NaN error) counts as missing
    bad = series((0.08, 0.02, 0.005))
    bad[-1] = dict(bad[-1], error=math.nan)
    assert by_quantity(drops.convergence_records(bad), "first 3")["passed"] is False


def test_dt_half_record_is_the_relative_period_change_within_half_a_percent():
    base = [period_rec(drops.BASE_CASE, k, 0.02) for k in drops.FIT_PERIODS]
    assert drops.dt_half_records(base) == []
    ok = drops.dt_half_records(base + [period_rec(drops.DT_HALF_CASE, k, 0.024, steps=6000)
                                       for k in drops.FIT_PERIODS])
    assert len(ok) == len(drops.FIT_PERIODS) and all("dt/2" in r["quantity"] for r in ok)
    r = by_quantity(ok, "first 3")
    assert r["error"] == pytest.approx(0.004 / 1.02) and r["passed"] is True and r["step_ratio"] == 2.0
    moved = drops.dt_half_records(base + [period_rec(drops.DT_HALF_CASE, k, 0.027) for k in drops.FIT_PERIODS])
    assert all(r["passed"] is False for r in moved)
    alone = drops.dt_half_records([period_rec(drops.DT_HALF_CASE, k, 0.027) for k in drops.FIT_PERIODS])
    assert all(r["passed"] is False and drops.BASE_CASE in r["reason"] for r in alone)


def test_equal_oh_record_compares_the_period_errors():
    base = [period_rec(drops.BASE_CASE, k, 0.020) for k in drops.FIT_PERIODS]
    near = drops.equal_oh_records(base + [period_rec(drops.EQUAL_OH_CASE, k, 0.024) for k in drops.FIT_PERIODS])
    assert all(r["passed"] is True and r["error"] == pytest.approx(0.004) for r in near)
    far = drops.equal_oh_records(base + [period_rec(drops.EQUAL_OH_CASE, k, 0.014) for k in drops.FIT_PERIODS])
    assert all(r["passed"] is False for r in far)


def test_derived_records_replace_their_earlier_versions():
    recs = series((0.08, 0.02, 0.005))
    first = cases.replace_derived(recs, drops.DERIVED)
    again = cases.replace_derived(first, drops.DERIVED)
    assert len(again) == len(first) == len(recs) + len(drops.FIT_PERIODS)


def test_only_takes_a_group_or_one_case():
    from mpsmpi.harness import validate

    one = cases.select(validate.CASES, [drops.oscillation_case(2, 10)])
    assert [c.name for c in one] == [drops.oscillation_case(2, 10)]
    group = cases.select(validate.CASES, ["droplet_oscillation", drops.oscillation_case(2, 10)])
    assert len(group) == len(validate.CASES["droplet_oscillation"])
    names = {c.name for c in group}
    for N in (10, 20, 40):
        assert drops.oscillation_case(2, N) in names
    assert {drops.oscillation_case(3, 20), drops.DT_HALF_CASE} <= names


def first_frame(count, t0=0.0, lost=0):
    """The ``open_frames(out, frames=slice(0, 1))`` of a run whose first frame (at ``t0``)
    holds ``count`` fluid particles and ``lost`` NaN rows."""
    import xarray as xr

    pos = np.zeros((1, count + lost, 2))
    pos[0, :lost] = np.nan
    return xr.Dataset({"position": (("time", "particle", "dim"), pos)}, coords={"time": [t0]})


def test_area_radius_is_the_disc_of_the_first_frames_finite_particles(monkeypatch):
    import mpsmpi.output

    sc = load_scene("jobs/droplet_mode2.toml")                  # l0 = 5e-5 m
    monkeypatch.setattr(mpsmpi.output, "open_frames", lambda out, group="fluid", frames=None: first_frame(1264, lost=3))
    # the shipped R/l0 = 20 lattice: N l0^2 = 1.0059 pi R^2 (docs/journal/convergence.md 10.4)
    assert drops.area_radius(sc, "x.h5") == pytest.approx(5e-5 * math.sqrt(1264 / math.pi))
    assert (drops.area_radius(sc, "x.h5") / 1e-3) ** 2 == pytest.approx(1.00586, abs=1e-5)
    monkeypatch.setattr(mpsmpi.output, "open_frames", lambda out, group="fluid", frames=None: first_frame(1264, 1e-5))
    with pytest.raises(ValueError, match="t = 0"):
        drops.area_radius(sc, "x.h5")


def test_drop_records_fit_the_first_2_and_3_periods_and_read_the_amplitude(monkeypatch):
    import mpsmpi.output
    from analysis.viscous_cylinder import viscous_cylinder_mode

    sc = load_scene("jobs/droplet_mode2.toml")
    T_nominal, gamma = drops.drop_reference(sc)
    # 2D at the scene's R: the exact viscous mode's period (0.43 % above Lamb's), Lamb's damping as the target
    assert T_nominal == pytest.approx(9.565e-3, rel=1e-3) and gamma == pytest.approx(40.0)
    T_lamb, _ = drops.lamb_reference(sc)
    assert T_lamb == pytest.approx(9.524e-3, rel=1e-3)
    # a synthetic run of 1320 particles: R_A = 1.0249 mm, a period 3.7 % above the nominal R's, so that
    # a record read at R would miss the 2 % below by far
    monkeypatch.setattr(mpsmpi.output, "open_frames", lambda out, group="fluid", frames=None: first_frame(1320))
    R_A = 5e-5 * math.sqrt(1320 / math.pi)
    T_ref, gamma_A = drops.drop_reference(sc, "x.h5")
    assert T_ref == pytest.approx(viscous_cylinder_mode(0.0728, 1000.0, R_A, 1e-5, 2)[1], rel=1e-12)
    assert T_ref / T_nominal == pytest.approx((R_A / 1e-3) ** 1.5, rel=2e-3) and gamma_A == gamma
    t = np.arange(1, 3001) * 1e-5                      # 30 ms
    T = 1.02 * T_ref                                   # 2 % long
    y = 2 * 0.025 * np.exp(-gamma * t) * np.sin(2 * math.pi * t / T)   # deformation = 2 eps
    monkeypatch.setattr(drops, "drop_signal", lambda sc, out: (t, y))
    monkeypatch.setattr(drops, "run_info", lambda out: dict(INFO))
    recs = drops.drop_records("c", sc, "x.h5", target=0.03, damping_target=0.15)
    for k in (2, 3):
        r = by_quantity(recs, f"first {k} periods")
        assert r["reference"] == T_ref
        assert r["error"] == pytest.approx(0.02, abs=1e-4) and r["passed"] is True
        assert r["error_vs_lamb"] == pytest.approx(1.02 * T_ref / T_lamb - 1, abs=1e-4)
        assert r["reference_name"] == drops.EXACT_2D and "area radius" in r["reference_name"]
        assert (r["area_radius_m"], r["nominal_radius_m"]) == (pytest.approx(R_A), 1e-3)
    # the damping target stays the issue's, at the scene's R
    assert by_quantity(recs, "damping")["reference"] == pytest.approx(40.0)
    amp = by_quantity(recs, "initial relative amplitude")
    assert amp["measured"] == pytest.approx(0.025, rel=1e-3) and amp["passed"] is True
    assert by_quantity(recs, "damping")["measured"] == pytest.approx(gamma, rel=1e-3)
    assert not any("note" in r for r in recs)
    # 4 % long misses the 3 % target in both windows; too large a start misses the amplitude
    y4 = 2 * 0.04 * np.exp(-gamma * t) * np.sin(2 * math.pi * t / (1.04 * T_ref))
    monkeypatch.setattr(drops, "drop_signal", lambda sc, out: (t, y4))
    recs = drops.drop_records("c", sc, "x.h5", target=0.03)
    assert [r["passed"] for r in recs if "period (s)" in r["quantity"]] == [False, False]
    assert by_quantity(recs, "initial relative amplitude")["passed"] is False
    # a fitted damping far from the theory's is noted beside the period (which is still judged)
    y3 = 2 * 0.025 * np.exp(-3 * gamma * t) * np.sin(2 * math.pi * t / T)
    monkeypatch.setattr(drops, "drop_signal", lambda sc, out: (t, y3))
    recs = drops.drop_records("c", sc, "x.h5", target=0.03)
    assert all("not the clean damped mode" in r["note"] and r["passed"] is True
               for r in recs if "period (s)" in r["quantity"])


def test_water_drop_period_fails_with_lost_particles():
    recs = [period_rec("w", k, 0.01) for k in (2, 3)] + [dict(period_rec("w", 2, 0.0), quantity="particles lost")]
    out = drops.require([dict(r) for r in recs], False, "3 particles lost")
    assert [r["passed"] for r in out if " period (s)" in r["quantity"]] == [False, False]
    assert all("3 particles lost" in r["reason"] for r in out if " period (s)" in r["quantity"])
    assert drops.require([dict(r) for r in recs], True, "")[0]["passed"] is True


def test_merging_drops_touch_at_one_l0():
    from mpsmpi.geometry import fluid_particles

    sc = load_scene("jobs/merging_drops.toml")
    a, b = (fluid_particles(f, sc.l0)[0] for f in sc.fluids)
    gap = np.min(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2))
    assert gap == pytest.approx(sc.l0, rel=1e-9)
    assert sc.gravity is None and all(f.velocity is None and f.velocity_field is None for f in sc.fluids)
    assert drops.merged_radius(sc) == pytest.approx(math.sqrt(2) * 0.5e-3)


def eps_and_oh(sc):
    T_ref, _ = drops.drop_reference(sc)
    R = sc.fluids[0].semi_axes[0]
    eps = sc.fluids[0].velocity_field.amplitude / (2 * math.pi / T_ref * R)
    oh = sc.viscosity.nu * math.sqrt(sc.material.density / (sc.surface_tension.sigma * R))
    return R, eps, oh, T_ref


def test_the_equal_oh_twin_is_the_same_dimensionless_drop_in_another_liquid():
    base, twin = load_scene("jobs/droplet_mode2.toml"), load_scene("jobs/droplet_equal_oh.toml")
    R1, eps1, oh1, T1 = eps_and_oh(base)
    R2, eps2, oh2, T2 = eps_and_oh(twin)
    assert oh2 == pytest.approx(oh1, rel=1e-4) and eps2 == pytest.approx(eps1, rel=1e-3)
    assert R2 / twin.l0 == pytest.approx(R1 / base.l0)
    assert (twin.surface_tension.sigma, twin.material.density, R2) != (base.surface_tension.sigma,
                                                                       base.material.density, R1)
    # every time scales with the drop's: t_end, dt_max and the frames
    k = T2 / T1
    for f in (lambda s: s.time.t_end, lambda s: s.time.dt_max, lambda s: s.output.every):
        assert f(twin) / f(base) == pytest.approx(k, rel=1e-3)


@pytest.mark.parametrize("scene", ["jobs/droplet_mode2.toml", "jobs/droplet_mode3.toml", "jobs/water_drop.toml",
                                   "jobs/3d/droplet_mode2.toml"])
def test_the_issue_drops_start_at_most_3_percent_deformed_and_run_3_periods(scene):
    sc = load_scene(scene)
    R, eps, _, T_ref = eps_and_oh(sc)
    assert 0.02 <= eps <= drops.AMPLITUDE_MAX
    assert sc.time.t_end >= 3 * T_ref


def test_dt_half_is_half_the_binding_capillary_step_of_the_r20_drop():
    sc = load_scene("jobs/droplet_mode2.toml")
    cap = sc.time.capillary_number * math.sqrt(sc.material.density * sc.l0 ** 3 /
                                               (2 * math.pi * sc.surface_tension.sigma))
    viscous = sc.time.viscous_number * sc.l0 ** 2 / sc.viscosity.nu
    assert cap < min(sc.time.dt_max, viscous)               # the capillary limit is the step
    assert drops.DT_HALF == pytest.approx(cap / 2, rel=2e-3)


def test_harmonic_moment_reads_the_relative_amplitude_of_a_perturbed_disc_and_ball():
    from analysis.oscillation import deformation, harmonic_moment, relative_amplitude

    g = np.arange(-1.2, 1.2, 0.004) + 0.002
    X, Y = np.meshgrid(g, g)
    p = np.c_[X.ravel(), Y.ravel()]
    th, r = np.arctan2(p[:, 1], p[:, 0]), np.hypot(p[:, 0], p[:, 1])
    for n in (2, 3, 4):
        disc = p[r <= 1 + 0.02 * np.cos(n * th)]
        assert relative_amplitude(harmonic_moment(disc, n), n, 2) == pytest.approx(0.02, rel=0.05)
    assert harmonic_moment(p[r <= 1 + 0.02 * np.cos(2 * th)], 2) == pytest.approx(
        deformation(p[r <= 1 + 0.02 * np.cos(2 * th)]))
    # about a turned axis the moment reads the turned mode, and nothing of it on the x axis
    a = np.radians(45.0)
    for n in (2, 3):
        turned = p[r <= 1 + 0.02 * np.cos(n * (th - a))]
        assert relative_amplitude(harmonic_moment(turned, n, a), n, 2) == pytest.approx(0.02, rel=0.05)
    assert abs(harmonic_moment(p[r <= 1 + 0.02 * np.cos(2 * (th - a))], 2)) < 1e-3
    g = np.arange(-1.1, 1.1, 0.03) + 0.015
    X, Y, Z = np.meshgrid(g, g, g)
    q = np.c_[X.ravel(), Y.ravel(), Z.ravel()]
    rr = np.linalg.norm(q, axis=1)
    c = q[:, 0] / rr
    ball = q[rr <= 1 + 0.03 * 0.5 * (3 * c ** 2 - 1)]
    assert relative_amplitude(deformation(ball), 2, 3) == pytest.approx(0.03, rel=0.08)


BAD = Path(__file__).parent / "bad_scenes"


@pytest.mark.parametrize("name", ["velocity_field_mode_one", "velocity_field_mode_too_fine"])
def test_a_mode_below_2_or_finer_than_8_l0_is_refused_by_check_and_run(name, tmp_path):
    path = BAD / f"{name}.toml"
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    for cmd in (["check", str(path)], ["run", str(path), "-o", str(tmp_path / "out.h5")]):
        r = subprocess.run([sys.executable, "-m", "mpsmpi", *cmd], capture_output=True, text=True, env=env,
                           timeout=120)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1, r.stderr
        assert f"{path}: fluid[0].velocity_field.mode: " in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_the_finest_mode_the_resolution_carries_is_accepted():
    # R/l0 = 20: 2 pi 20 / 15 = 8.4 l0 passes, 16 (7.85 l0) is refused (tests/bad_scenes)
    from mpsmpi.scene import SceneError, parse_scene, read_toml

    data, text = read_toml(BAD / "velocity_field_mode_too_fine.toml")
    data["fluid"][0]["velocity_field"]["mode"] = 15
    assert parse_scene(data, "x.toml", text).fluids[0].velocity_field.mode == 15
    data["fluid"][0]["velocity_field"]["mode"] = 16
    with pytest.raises(SceneError, match="n <= 15"):
        parse_scene(data, "x.toml", text)
