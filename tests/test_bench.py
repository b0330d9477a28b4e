"""make bench: one case measured in-process, and the summary records (scaling, growth, overhead, targets)."""
import numpy as np
import pytest
from mpi4py import MPI

from mpsmpi.harness import bench


def test_measure_case_reports_step_floor_and_memory():
    rec = bench.measure_case(MPI.COMM_SELF, "tiny", "jobs/dam_break.toml", {"l0": 0.008}, (), steps=3, warmup=1,
                             floor_reps=3)
    for key in ("case", "particles", "ranks", "steps", "us_per_particle_step", "ppe_floor_us_per_particle",
                "ratio_to_floor", "ppe_iterations_mean", "stage_ms", "bytes_per_particle"):
        assert key in rec, key
    assert rec["ranks"] == 1 and rec["steps"] == 3 and rec["particles"] > 500
    # the floor is only the solve: it is cheaper than the whole step that contains it
    assert 0 < rec["ppe_floor_ms"] and rec["ratio_to_floor"] > 1
    assert rec["stage_ms"]["ppe_solve"] > 0 and rec["stage_ms"]["neighbour"] > 0
    # CPU time per stage (thread time): positive, and not more than the wall time the stage took
    cpu = rec["stage_cpu_ms"]
    assert cpu["ppe_solve"] > 0 and cpu["neighbour"] > 0
    assert all(cpu[k] <= rec["stage_ms"][k] * 1.05 + 0.05 for k in cpu)
    assert 1 <= rec["floor_iterations_mean"] <= 50
    assert rec["rss_total_bytes_per_particle"] >= rec["bytes_per_particle"]
    # a system of fewer than SMALL_SYSTEM_ROWS rows: CG + Jacobi, its floor too; issue 6's floor beside it
    # is CG + BoomerAMG from a zero guess (5-8 iterations)
    assert rec["ppe_method"] == "cg+jacobi" and rec["floor_iterations_mean"] > 10
    assert rec["ppe_floor_zero_guess_ms"] > 0 and 1 <= rec["floor_zero_guess_iterations_mean"] <= 10
    assert rec["ratio_to_zero_guess_floor"] == pytest.approx(rec["step_ms"] / rec["ppe_floor_zero_guess_ms"])
    # no launch time given: no start-up claimed, but its in-process parts are there
    assert rec["startup_s"] is None and rec["startup_parts_s"]["first_step"] > 0


def test_startup_is_counted_from_the_launch_time():
    import time

    launched = time.time() - 2.0       # as if the process had taken 2 s to reach measure_case
    rec = bench.measure_case(MPI.COMM_SELF, "tiny", "jobs/dam_break.toml", {"l0": 0.01}, (), steps=1, warmup=1,
                             floor_reps=1, launched_at=launched)
    parts = rec["startup_parts_s"]
    assert rec["startup_s"] >= 2.0 + parts["first_step"]
    assert rec["startup_s"] == pytest.approx(sum(parts.values()), abs=0.05)


def test_small_drop_cases_are_the_csf_drop_at_r_over_l0_20_and_40():
    for case, ratio in (("droplet_csf_1e3", 20), ("droplet_csf_5e3", 40)):
        scene_path, overrides, drop, group = bench.CASES[case]
        scene = bench.build_scene(scene_path, overrides, drop)
        assert group == "small" and scene.surface_tension is not None
        assert type(scene.surface_tension).__name__.lower().startswith("csf") or \
            getattr(scene.surface_tension, "model", "csf") == "csf"
        assert 1e-3 / scene.l0 == pytest.approx(ratio)


def test_3d_case_reports_the_same_fields():
    # the 3D bench case's scene and overrides, at a coarse l0 (14 000 particles instead of 1e5)
    scene, overrides, drop, group = bench.CASES["dam_break_3d_1e5"]
    assert group == "3d" and bench.build_scene(scene, overrides, drop).dim == 3
    rec = bench.measure_case(MPI.COMM_SELF, "dam_break_3d_1e5", scene, dict(overrides, l0=0.01), drop, steps=2,
                             warmup=1, floor_reps=3)
    for key in ("case", "particles", "ranks", "steps", "us_per_particle_step", "ppe_floor_us_per_particle",
                "ratio_to_floor", "ppe_iterations_mean", "stage_ms", "bytes_per_particle"):
        assert key in rec, key
    assert rec["ranks"] == 1 and rec["steps"] == 2 and rec["particles"] > 10_000
    assert 0 < rec["ppe_floor_ms"] < rec["step_ms"] and rec["ratio_to_floor"] > 1
    assert rec["stage_ms"]["ppe_solve"] > 0 and rec["stage_ms"]["neighbour"] > 0
    assert 1 <= rec["ppe_iterations_mean"] <= 50 and rec["bytes_per_particle"] > 0
    # with a 2-rank run of it the summary has its scaling record, and it stays out of the 2D growth curve
    two = dict(rec, ranks=2, step_ms=0.6 * rec["step_ms"], ppe_floor_ms=0.7 * rec["ppe_floor_ms"])
    recs = [rec, two, _case("dam_break_1e4", 10_000, 1, 40.0, 10.0), _case("dam_break_1e5", 100_000, 1, 500.0, 250.0)]
    out = bench.summarise(recs, 2)
    sc = [r for r in out if r["record"] == "scaling" and r["case"] == "dam_break_3d_1e5"]
    assert len(sc) == 1 and sc[0]["efficiency"] == pytest.approx(1 / 0.6 / 2)
    (gr,) = [r for r in out if r["record"] == "growth"]
    assert (gr["from"], gr["to"]) == ("dam_break_1e4", "dam_break_1e5")


def test_scene_without_a_table_has_no_such_effect():
    with_st = bench.build_scene("jobs/droplet_oscillation.toml", {"l0": 1e-4}, ())
    without = bench.build_scene("jobs/droplet_oscillation.toml", {"l0": 1e-4}, ("surface_tension",))
    assert with_st.surface_tension is not None and without.surface_tension is None
    assert with_st.l0 == without.l0 == 1e-4


def _case(case, n, ranks, step_ms, floor_ms):
    return {"record": "case", "case": case, "particles": n, "ranks": ranks, "step_ms": step_ms,
            "us_per_particle_step": step_ms * 1e3 / n, "ppe_floor_ms": floor_ms,
            "ratio_to_floor": step_ms / floor_ms, "ppe_floor_us_per_particle": floor_ms * 1e3 / n,
            "ppe_iterations_mean": 6.0, "bytes_per_particle": 1000.0,
            "stage_ms": {"ppe_solve": 0.8 * floor_ms, "neighbour": 0.1 * step_ms}}


def test_summary_scaling_growth_overhead_and_targets():
    recs = [_case("dam_break_1e4", 10_000, 1, 40.0, 10.0), _case("dam_break_1e4", 10_000, 2, 25.0, 7.0),
            _case("dam_break_1e5", 100_000, 1, 500.0, 250.0), _case("dam_break_1e5", 100_000, 2, 270.0, 150.0),
            _case("droplet_1e5", 100_000, 2, 200.0, 100.0), _case("droplet_csf_1e5", 100_000, 2, 280.0, 100.0)]
    out = {(r["record"], r.get("case"), str(r.get("ranks"))): r for r in bench.summarise(recs, 2)}
    sc = out[("scaling", "dam_break_1e5", "[1, 2]")]
    assert sc["efficiency"] == pytest.approx(500 / 270 / 2)
    assert sc["floor_efficiency"] == pytest.approx(250 / 150 / 2)
    gr = out[("growth", None, "1")]
    assert gr["ratio"] == pytest.approx((500 / 100_000) / (40 / 10_000))
    ov = out[("overhead", "droplet_csf_1e5", "2")]
    assert ov["added_cost"] == pytest.approx(0.4)
    targets = {t["what"]: t for t in out[("targets", None, "None")]["targets"]}
    assert targets["step / PPE floor, dam_break_1e5, np 2"]["met"] is True       # 1.8 <= 2
    assert targets["efficiency 1 -> 2 ranks, dam_break_1e5"]["met"] is True      # 0.93 >= 0.85
    assert targets["per-particle-step growth dam_break_1e4 -> dam_break_1e5, np 1"]["met"] is True  # 1.25
    assert targets["added cost droplet_csf_1e5 vs droplet_1e5, np 2"]["met"] is False  # 0.40 > 0.30
    assert "efficiency" in bench.format_table(recs + bench.summarise(recs, 2))


def test_repeats_read_the_median_run_and_the_median_paired_efficiency():
    # three interleaved pairs; the second is disturbed on 2 ranks (a noisy minute)
    runs = [(500.0, 270.0), (520.0, 400.0), (480.0, 262.0)]
    recs = []
    for rep, (one, two) in enumerate(runs):
        recs += [dict(_case("dam_break_1e5", 100_000, 1, one, 250.0), repeat=rep),
                 dict(_case("dam_break_1e5", 100_000, 2, two, 150.0), repeat=rep)]
    out = bench.summarise(recs, 2)
    sc = next(r for r in out if r["record"] == "scaling")
    effs = [a / b / 2 for a, b in runs]
    assert sc["efficiency_repeats"] == pytest.approx(effs)
    assert sc["efficiency"] == pytest.approx(sorted(effs)[1])        # the median pair, not the median runs' ratio
    med = {r["ranks"]: r for r in bench.median_records(recs)}
    assert med[1]["step_ms"] == 500.0 and med[2]["step_ms"] == 270.0
    assert med[2]["step_ms_repeats"] == [270.0, 400.0, 262.0]
    assert bench.format_table(recs + out).count("dam_break_1e5  ") == 2   # one table row per (case, ranks)
    assert "the 3 repeats 93 / 65 / 92 %" in bench.format_table(recs + out)


def test_bad_override_is_a_scene_error_before_any_run(tmp_path, capsys):
    out = tmp_path / "bench"
    rc = bench.main(["--cases", "dam_break_1e4", "--out", str(out),
                     "--set", "pressure.preconditioner_reuse_steps=-1"])
    assert rc == 2 and not out.exists()
    assert "jobs/dam_break.toml: pressure.preconditioner_reuse_steps: must be >= 0" in capsys.readouterr().err


def test_issue_27_targets_met_or_missed_with_the_measured_number():
    small = dict(_case("droplet_csf_1e3", 1264, 1, 20.0, 10.0), startup_s=0.8)     # ratio 2.0 > 1.5
    small2 = dict(_case("droplet_csf_1e3", 1264, 2, 14.0, 10.0), startup_s=1.4)    # ratio 1.4, start-up missed
    big = dict(_case("dam_break_1e5", 100_000, 1, 300.0, 250.0), ppe_floor_zero_guess_ms=500.0)  # 1.2; 0.6
    lo = _case("dam_break_1e4", 10_000, 1, 13.0, 10.0)                                 # 1.3; growth 1.2 / 1.3
    out = bench.summarise([small, small2, big, lo], 2)
    t27 = {t["what"]: t for t in next(r for r in out if r["record"] == "targets")["targets"] if t["issue"] == 27}
    assert t27["step / PPE floor (1e3-1e4), droplet_csf_1e3, np 1"]["met"] is False
    assert t27["step / PPE floor (1e3-1e4), droplet_csf_1e3, np 1"]["measured"] == pytest.approx(2.0)
    assert t27["step / PPE floor (1e3-1e4), droplet_csf_1e3, np 1"]["target"] == "<= 1.5"
    assert t27["step / PPE floor (1e3-1e4), droplet_csf_1e3, np 2"]["met"] is True
    assert t27["step / PPE floor (1e3-1e4), dam_break_1e4, np 1"]["met"] is True
    assert t27["step / PPE floor (1e5-1e6), dam_break_1e5, np 1"]["met"] is True               # 1.2 <= 1.3
    assert t27["step / PPE floor (1e5-1e6), dam_break_1e5, np 1"]["target"] == "<= 1.3"
    zero = t27["step / zero-guess PPE floor (issue 6's), dam_break_1e5, np 1"]
    assert zero["measured"] == pytest.approx(0.6) and zero["met"] is True
    growth = t27["growth of step / floor dam_break_1e4 -> dam_break_1e5, np 1"]
    assert growth["measured"] == pytest.approx(1.2 / 1.3) and growth["met"] is True
    assert t27["start-up (launch to first step done), droplet_csf_1e3, np 1"]["met"] is True
    assert t27["start-up (launch to first step done), droplet_csf_1e3, np 2"]["met"] is False
    assert not any("start-up" in w and "dam_break" in w for w in t27)                 # no start-up measured there
    assert "issue 27" in bench.format_table([small, small2, big, lo] + out)


def test_attraction_case_is_the_records_configuration_against_the_same_pressure_without_it():
    from mpsmpi.harness.cases import ATTRACTION_MPH

    scene_path, overrides, drop, group = bench.CASES["droplet_attraction_1e5"]
    base_path, base_over, base_drop, base_group = bench.CASES["droplet_mph_1e5"]
    att = bench.build_scene(scene_path, overrides, drop)
    base = bench.build_scene(base_path, base_over, base_drop)
    assert scene_path == base_path and group == base_group == "surface"
    assert bench.BASELINE["droplet_attraction_1e5"] == "droplet_mph_1e5"
    assert att.surface_tension.model == "attraction" and base.surface_tension is None
    assert att.surface_tension.gradient_weight == "stress_free" == ATTRACTION_MPH["surface_tension.gradient_weight"]
    # the same pressure model and constants on both sides: the added cost is the effect's
    assert att.pressure == base.pressure and att.pressure.model == "mph"
    assert att.l0 == base.l0 == 5.6e-6
    # one dt for both (the MPH system depends on dt), below the attraction's capillary limit
    assert att.time.dt_max == base.time.dt_max == 3.0e-7
    # about 1e5 particles: the R = 1 mm disc at l0 = 5.6 um
    assert 0.9e5 < 3.14159 * (1e-3 / att.l0) ** 2 < 1.1e5


def test_attraction_case_measured_in_process_times_the_effect():
    scene, overrides, drop, _ = bench.CASES["droplet_attraction_1e5"]
    rec = bench.measure_case(MPI.COMM_SELF, "droplet_attraction_1e5", scene, dict(overrides, l0=1e-4), drop, steps=2,
                             warmup=1, floor_reps=1)
    assert rec["particles"] > 200 and 0 < rec["dt_s"] <= 3.0e-7
    assert rec["stage_ms"]["effect_surface_tension"] > 0 and rec["stage_ms"]["ppe_solve"] > 0


def test_attraction_overhead_is_a_target_and_the_mph_pressure_is_reported_beside_it():
    recs = [dict(_case("droplet_1e5", 100_000, 1, 200.0, 100.0), step_cpu_ms=190.0),
            dict(_case("droplet_mph_1e5", 100_000, 1, 300.0, 150.0), step_cpu_ms=280.0),
            dict(_case("droplet_attraction_1e5", 100_000, 1, 420.0, 150.0), step_cpu_ms=350.0)]
    out = bench.summarise(recs, 1)
    ov = {(r["case"], r["baseline"]): r for r in out if r["record"] == "overhead"}
    att = ov[("droplet_attraction_1e5", "droplet_mph_1e5")]
    assert att["added_cost"] == pytest.approx(0.4) and att["added_cost_cpu"] == pytest.approx(0.25)
    assert att["target"] == 0.30
    assert ov[("droplet_mph_1e5", "droplet_1e5")]["target"] is None
    assert ov[("droplet_attraction_1e5", "droplet_1e5")]["added_cost"] == pytest.approx(1.1)
    targets = {t["what"]: t for t in next(r for r in out if r["record"] == "targets")["targets"]}
    assert targets["added cost droplet_attraction_1e5 vs droplet_mph_1e5, np 1"]["met"] is False   # 0.40 > 0.30
    assert not any("vs droplet_1e5" in w and "attraction" in w for w in targets)
    assert not any("droplet_mph_1e5 vs" in w for w in targets)
    table = bench.format_table(recs + out)
    assert "(CPU +25 %)" in table and "(reported, no target)" in table
