"""Validation targets of the foundation (the same analyses `make validate` runs,
on 1 rank, in-process)."""
import numpy as np
import pytest
from mpi4py import MPI

from analysis.dam_break import anchored_comparison, front_error, front_series
from analysis.hydrostatic import bottom_pressure
from mpsmpi.output import open_frames
from mpsmpi.runner import run
from mpsmpi.scene import load_scene


@pytest.mark.slow
def test_hydrostatic_bottom_pressure_within_5_percent(tmp_path):
    sc = load_scene("jobs/hydrostatic.toml")
    _, path = run(sc, tmp_path / "hs.h5", MPI.COMM_SELF, progress=False)
    fr = open_frames(path)
    H = sc.fluids[0].hi[1]
    late = np.nonzero(fr.time.values >= sc.time.t_end - 0.2 - 1e-9)[0]
    res = [bottom_pressure(fr.position.values[k], fr.pressure.values[k], 0.0, sc.l0, 1000.0, 9.81, H) for k in late]
    p, ref = np.mean([r["p_bottom"] for r in res]), res[0]["p_ref"]
    print(f"hydrostatic bottom pressure {p:.1f} Pa vs rho g (H - y) = {ref:.1f} Pa: error {(p - ref) / ref:+.2%}")
    assert abs(p - ref) / ref < 0.05


def _column_front(tmp_path, name, height):
    """(t, front) of jobs/dam_break.toml at l0 = a/10 (1 rank) with a column ``height`` m high."""
    import dataclasses

    sc = load_scene("jobs/dam_break.toml", {"l0": 0.01, "time.dt_max": 5.0e-4})
    sc = dataclasses.replace(sc, fluids=(dataclasses.replace(sc.fluids[0], hi=(0.1, height)),))
    _, path = run(sc, tmp_path / f"{name}.h5", MPI.COMM_SELF, progress=False)
    return front_series(open_frames(path), sc.l0)


def test_dam_break_on_martin_moyces_clock_a_sqrt2_column_or_another_anchor_misses(tmp_path):
    """Issue 23: the comparison is M&M's own (column 2 a high, T shifted so that Z = 1.44
    falls on the series' T there); the wrong column, the wrong anchor or the release's
    clock must miss the 5 % target. Measured at a/10 (1 rank, 460 steps each): worst error
    from the anchor to T = 3, 2 a column -10.0 % (a = 1.125 in; -14 % front speed, late in the
    run the front is slower than the experiment) / -3.2 % (2.25 in); sqrt(2) a column
    -13.0 / -5.9 %; the 2 a column anchored at Z = 2.3 +6.0 % at T = 1.21 and -6.8 % at 2.95
    (1.125 in); raw
    clock +20.3 / +18.3 % (docs/journal/dam_break.md)."""
    t, x = _column_front(tmp_path, "2a", 0.2)
    ts, xs = _column_front(tmp_path, "sqrt2a", 0.1414213562)
    for series in ("a_1.125in", "a_2.25in"):
        right = anchored_comparison(t, x, 0.1, 9.81, series)["worst"]["rel_error"]
        sqrt2 = anchored_comparison(ts, xs, 0.1, 9.81, series)["worst"]["rel_error"]
        raw = max(abs(r["rel_error"]) for r in front_error(t, x, 0.1, 9.81, series=series))
        print(f"{series}: 2a {right:+.1%}, sqrt(2) a {sqrt2:+.1%}, raw clock {raw:.1%}")
        assert abs(sqrt2) > 0.05 and abs(right) < abs(sqrt2)
        assert raw > 0.05
    moved = anchored_comparison(t, x, 0.1, 9.81, "a_1.125in", anchor_Z=2.3)["worst"]["rel_error"]
    print(f"a_1.125in anchored at Z = 2.3: {moved:+.1%}")
    assert abs(moved) > 0.05


def test_run_case_runs_the_scene_and_turns_a_failure_into_one_failed_record(monkeypatch, tmp_path):
    """cases.run_case (every 2D and 3D case): the measure gets the scene with the
    overrides; a failed run or a ValueError of the measure gives one failed record."""
    import math

    from mpsmpi.harness import cases

    calls = []
    rc = {"value": 0}

    def fake_run(scene, out, np_, over, extra=()):
        calls.append((scene, out, np_, over, tuple(extra)))
        return rc["value"], 0.0, "error: boom"

    monkeypatch.setattr(cases, "run_scene", fake_run)
    over = {"surface_tension.model": "potential"}
    out = tmp_path / "c_potential_1.h5"

    def measure(case, sc, path):
        return [{"case": case, "model": sc.surface_tension.model, "path": path}]

    def case(name, fn):
        return cases.Case(name, "jobs/droplet_oscillation.toml", "q", fn, over)

    recs = cases.run_case(case("c[id=1,model=potential]", measure), 3, tmp_path)
    assert recs == [{"case": "c[id=1,model=potential]", "model": "potential", "path": out}]
    assert calls == [("jobs/droplet_oscillation.toml", out, 3, over, ("--overwrite",))]

    def bad_fit(case, sc, path):
        raise ValueError("the data span only ~0.5 periods")

    (r,) = cases.run_case(case("c[2]", bad_fit), 1, tmp_path)
    assert (r["case"], r["quantity"], r["passed"], r["reason"]) == ("c[2]", "q", False,
                                                                     "the data span only ~0.5 periods")
    assert math.isnan(r["measured"])
    rc["value"] = 1
    (r,) = cases.run_case(case("c[3]", measure), 1, tmp_path)
    assert (r["case"], r["passed"], r["reason"]) == ("c[3]", False, "error: boom")


def test_validate_only_keeps_records_written_by_another_run_meanwhile(tmp_path, monkeypatch):
    """``--only`` merges its records into summary.json as the file is when it
    finishes: a second ``--only`` run that wrote its records in the meantime
    keeps them (both used to read the file at their start, the last writer won)."""
    import json

    from mpsmpi.harness import cases, validate

    summary = tmp_path / "summary.json"
    rec = {"quantity": "q", "reference": 1.0, "measured": 1.0, "error": 0.0, "target": None, "passed": None,
           "l0": 1.0, "particles": 1, "ranks": 1, "steps": 1, "wall_s": 0.0}
    summary.write_text(json.dumps([dict(rec, case="a[old]"), dict(rec, case="b[old]")]))

    def case_a(case, np_, out_dir):
        # meanwhile another run (--only c) finishes and writes its record
        summary.write_text(json.dumps(json.loads(summary.read_text()) + [dict(rec, case="c[new]")]))
        return [dict(rec, case="a[new]")]

    monkeypatch.setattr(validate, "OUT", tmp_path)
    monkeypatch.setattr(validate, "CASES", {"a": [cases.Case("a", "a.toml", "q", None)]})
    monkeypatch.setattr(cases, "run_case", case_a)
    assert validate.main(["--only", "a"]) == 0
    cases_ = sorted(r["case"] for r in json.loads(summary.read_text()))
    assert cases_ == ["a[new]", "b[old]", "c[new]"]


def test_validate_only_an_unknown_case_is_one_line_and_exit_2(capsys):
    from mpsmpi.harness import validate

    with pytest.raises(SystemExit) as e:
        validate.main(["--only", "no_such_case"])
    assert e.value.code == 2
    assert "unknown case(s) no_such_case" in capsys.readouterr().err


def test_every_case_has_its_own_run_file_and_a_known_scene():
    from mpsmpi.harness import validate

    every = [c for group in validate.CASES.values() for c in group]
    assert len({c.file for c in every}) == len(every)
    assert len({c.name for c in every}) == len(every)
    for c in every:
        assert c.group in validate.CASES and c in validate.CASES[c.group]
        load_scene(c.scene, c.overrides)


def test_a_growing_oscillation_is_no_lamb_period_whatever_its_period():
    from mpsmpi.harness.validate import period_record

    fit = {"period": 0.0095, "damping": 30.0}
    assert period_record("c", 0.0095, fit, {})["passed"] is True
    assert period_record("c", 0.0090, fit, {})["passed"] is False          # 5 % off
    grows = period_record("c", 0.0095, dict(fit, damping=-76.0), {})
    assert grows["passed"] is False and "grows" in grows["reason"]
    # the 3D records take the same rule with their own target (5 %)
    assert period_record("c", 0.0095, dict(fit, period=0.0099), {}, 0.05, "3D")["passed"] is True
    assert period_record("c", 0.0095, dict(fit, period=0.0099, damping=-1.0), {}, 0.05, "3D")["passed"] is False


def test_the_attraction_wetting_records_and_only_they_run_on_a_slip_wall():
    # the wall's no-slip term pins a moving contact line (journal/attraction.md 11.3): the attraction's
    # wetting records judge the equilibrium angle on a slip wall; its other records and the CSF ones keep no-slip.
    # The same records, and only they, take the MPH pressure's smooth wall (the particle wall's compression
    # corrugates along the wall lattice and held their lines statically, journal/attraction.md 13)
    from mpsmpi.harness import validate

    every = [c for group in validate.CASES.values() for c in group]
    wetting = [c for c in every if c.group in ("wetting_spread", "sessile_drop_3d") and "model=attraction" in c.name]
    assert len(wetting) == 7
    for c in every:
        if c.group in ("wetting_spread", "sessile_drop_3d") or "model=attraction" in c.name:
            sc = load_scene(c.scene, c.overrides)
            assert sc.viscosity.wall == ("slip" if c in wetting else "no_slip"), c.name
            assert sc.pressure.wall == ("smooth" if c in wetting else "particles"), c.name
