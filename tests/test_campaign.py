"""Study campaigns: file format, point ids, resume, failures, analysis and report.

The end-to-end test runs a tiny study on jobs/hydrostatic.toml (2 x 2 runs of
40 steps, half of them under mpirun -n 2) through the command line, as
``make study`` does.
"""
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from analysis.cost import convergence_order, cost_summary, frontier
from mpsmpi.harness.campaign import (CampaignError, format_value, load_campaign, point_id, short_names)

ROOT = Path(__file__).resolve().parent.parent

TINY = """
base = "jobs/hydrostatic.toml"
analysis = "hydrostatic"
np = 1
timeout = 300

[axes]
l0 = [0.0125, 0.01, -1.0]     # -1: an impossible point, reported failed
np = [1, 2]

[set]
time.t_end = 0.02
"output.every" = 0.01
"""


def _write(tmp_path, text, name="tiny.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _campaign(*args):
    r = subprocess.run([sys.executable, "-m", "mpsmpi", "campaign", *map(str, args)], cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    return r.returncode, r.stdout + r.stderr


# ----------------------------------------------------------------------------- ids and points


def test_point_ids_are_readable_and_stable():
    names = short_names(["l0", "surface_tension.model"])
    assert names == {"l0": "l0", "surface_tension.model": "model"}
    assert point_id({"l0": 1e-4, "surface_tension.model": "csf"}, names) == "l0=0.0001_model=csf"
    # the same parameters always give the same id, whatever else is swept
    assert point_id({"l0": 6.666667e-5}, {"l0": "l0"}) == "l0=6.666667e-5"
    assert format_value(1e-10) == "1e-10" and format_value(2.0) == "2" and format_value(30) == "30"
    assert format_value("a/b c") == "a-b-c" and format_value(True) == "true"
    assert format_value([0.1, 2]) == "0.1,2"
    # keys sharing their last component keep enough of their path to differ
    amb = short_names(["surface.beta", "kernel.beta", "pressure.rtol"])
    assert amb == {"surface.beta": "surface.beta", "kernel.beta": "kernel.beta", "pressure.rtol": "rtol"}
    assert point_id({}, {}) == "base"


def test_product_and_explicit_points(tmp_path):
    prod = load_campaign(_write(tmp_path, """
base = "jobs/hydrostatic.toml"
analysis = "hydrostatic"
[axes]
l0 = [0.01, 0.005]
pressure.rtol = [1e-6, 1e-8, 1e-10]
[set]
"time.t_end" = 0.05
""", "prod.toml"))
    assert len(prod.points) == 6 and prod.np == 2
    assert [p.id for p in prod.points[:3]] == ["l0=0.01_rtol=1e-6", "l0=0.01_rtol=1e-8", "l0=0.01_rtol=1e-10"]
    assert prod.points[0].overrides == {"l0": 0.01, "pressure.rtol": 1e-6, "time.t_end": 0.05}
    assert all(not p.invalid for p in prod.points)

    expl = load_campaign(_write(tmp_path, """
base = "jobs/hydrostatic.toml"
analysis = "hydrostatic"
[[points]]
l0 = 0.01
[[points]]
l0 = 0.005
np = 1
[quick]
points = [{ l0 = 0.02 }]
np = 1
""", "expl.toml"))
    assert [p.id for p in expl.points] == ["l0=0.01", "l0=0.005_np=1"]
    assert expl.points[1].np == 1 and "np" not in expl.points[1].overrides
    quick = load_campaign(tmp_path / "expl.toml", quick=True)
    assert [p.id for p in quick.points] == ["l0=0.02"] and quick.np == 1 and expl.np == 2
    # l0 = 0.02 puts the tank's wall layers outside the domain: invalid, with the scene's reason
    assert "wall[0]" in quick.points[0].invalid
    assert quick.out_dir("R") == Path("R/expl/quick")


@pytest.mark.parametrize("text, key", [
    ('analysis = "hydrostatic"\n[axes]\nl0 = [0.01]', "base"),
    ('base = "jobs/nope.toml"\nanalysis = "hydrostatic"\n[axes]\nl0 = [0.01]', "base"),
    ('base = "jobs/hydrostatic.toml"\nanalysis = "periods"\n[axes]\nl0 = [0.01]', "analysis"),
    ('base = "jobs/hydrostatic.toml"\nanalysis = "hydrostatic"\n[axes]\nl0 = []', "axes.l0"),
    ('base = "jobs/hydrostatic.toml"\nanalysis = "hydrostatic"\n[axes]\nl0 = 0.01', "axes.l0"),
    ('base = "jobs/hydrostatic.toml"\nanalysis = "hydrostatic"\n[axes]\nl0 = [0.01]\n[[points]]\nl0 = 0.01',
     "points"),
    ('base = "jobs/hydrostatic.toml"\nanalysis = "hydrostatic"\naxis = 1\n[axes]\nl0 = [0.01]', "axis"),
    ('base = "jobs/hydrostatic.toml"\nanalysis = "hydrostatic"\n[axes]\nl0 = [0.01, 0.01]', "axes"),
    ('base = "jobs/hydrostatic.toml"\nanalysis = "hydrostatic"\n[axes]\nnp = [0]', "axes.np"),
    ('base = "jobs/hydrostatic.toml"\nanalysis = "hydrostatic"\n[axes]\nl0 = [0.01]\n[set]\nl0 = 0.02', "set.l0"),
    ('base = "jobs/hydrostatic.toml"\nanalysis = "hydrostatic"\n[axes]\nl0 = [0.01]\n[quick]\nl0 = [1]',
     "quick.l0"),
])
def test_bad_campaign_files_name_file_and_key(tmp_path, text, key):
    p = _write(tmp_path, text, "bad.toml")
    with pytest.raises(CampaignError) as e:
        load_campaign(p, quick=True)
    assert e.value.key == key and str(e.value).startswith(f"{p}: {key}: ")


def test_bad_campaign_file_exits_2(tmp_path):
    rc, out = _campaign(_write(tmp_path, 'base = "jobs/hydrostatic.toml"\nanalysis = "x"\n[axes]\nl0 = [1]'),
                        "--list")
    assert rc == 2 and "analysis: must be one of" in out


# ----------------------------------------------------------------------------- cost


def test_convergence_order_of_second_order_error():
    l0 = np.array([0.04, 0.02, 0.01, 0.005])
    fit = convergence_order(l0, 3.0 * l0 ** 2)
    assert fit["order"] == pytest.approx(2.0, abs=1e-12) and fit["C"] == pytest.approx(3.0)
    assert fit["levels"] == 4 and fit["rms_log10"] < 1e-12
    with pytest.raises(ValueError):
        convergence_order([0.02, 0.01], [1.0, 0.5])
    # orders are fitted per group of the other swept keys, only with >= 3 levels of l0
    recs = [{"id": f"{m}{x}", "params": {"l0": x, "model": m}, "error": c * x ** p}
            for m, c, p in (("csf", 2.0, 1.0), ("potential", 5.0, 2.0)) for x in l0]
    orders = {o["group"]["model"]: o["order"] for o in cost_summary(recs, ["l0", "model"])["orders"]}
    assert orders == pytest.approx({"csf": 1.0, "potential": 2.0})
    assert cost_summary(recs[:2], ["l0", "model"])["orders"] == []


def test_frontier_keeps_runs_nothing_cheaper_beats():
    cost = [1.0, 2.0, 3.0, 4.0, math.nan]
    err = [0.5, 0.6, 0.1, 0.1, 0.0]
    assert frontier(cost, err) == [0, 2]


# ----------------------------------------------------------------------------- end to end


@pytest.mark.slow
def test_tiny_study_runs_resumes_reports(tmp_path):
    camp = _write(tmp_path, TINY)
    out = tmp_path / "out"
    t0 = time.perf_counter()

    rc, log = _campaign(camp, "--out", out)
    print(log)
    assert rc == 1, "a failed point makes the campaign exit non-zero"
    good = ["l0=0.0125_np=1", "l0=0.0125_np=2", "l0=0.01_np=1", "l0=0.01_np=2"]
    for pid in good:
        with h5py.File(out / f"{pid}.h5", "r") as f:
            assert f.attrs["status"] == "complete"
    with h5py.File(out / "l0=0.01_np=2.h5", "r") as f:
        assert f.attrs["ranks"] == 2, "np is an axis: that point ran under mpirun -n 2"
    assert "failed l0=-1_np=1: l0: must be > 0" in log and "4/6 done, 2 failed" in log
    status = json.loads((out / "status.json").read_text())
    states = {p["id"]: p["state"] for p in status["points"]}
    assert states == {**dict.fromkeys(good, "done"), "l0=-1_np=1": "failed", "l0=-1_np=2": "failed"}

    rc, listing = _campaign(camp, "--out", out, "--list")
    assert rc == 0 and "4 done, 2 failed, 0 pending" in listing
    assert all(f"done     np={pid[-1]}  {pid}" in listing for pid in good)

    # a killed run: its file is gone, a stale .part (status "running") is left behind
    victim = out / "l0=0.01_np=1.h5"
    part = out / (victim.name + ".part")
    victim.rename(part)
    with h5py.File(part, "a") as f:
        f.attrs["status"] = "running"
    rc, listing = _campaign(camp, "--out", out, "--list")
    assert "pending  np=1  l0=0.01_np=1" in listing and "3 done, 2 failed, 1 pending" in listing

    before = {pid: os.stat(out / f"{pid}.h5").st_mtime_ns for pid in good if pid != "l0=0.01_np=1"}
    rc, log = _campaign(camp, "--out", out)
    print(log)
    assert rc == 1
    assert "l0=0.01_np=1: ok in" in log and log.count(": ok in") == 1, "only the killed point runs again"
    assert log.count("done, skipped") == 3
    assert {pid: os.stat(out / f"{pid}.h5").st_mtime_ns for pid in before} == before
    assert victim.exists() and not part.exists()

    # analysis: one Dataset over the axes and time, then the report
    from analysis.load import load_study
    from analysis.study import main as study_main

    ds = load_study(out)
    assert ds.kinetic_energy.dims == ("l0", "np", "time")
    assert ds.l0.attrs["units"] == "m" and ds.time.attrs["units"] == "s"
    assert ds.kinetic_energy.attrs["units"]
    assert list(ds.l0.values) == [0.0125, 0.01, -1.0] and list(ds.np.values) == [1, 2]
    assert ds.run_ranks.sel(l0=0.01, np=2) == 2 and ds.run_n_particles.sel(l0=0.01, np=1) > 0
    assert np.isnan(ds.run_wall_s.sel(l0=-1.0)).all() and ds.state.sel(l0=-1.0, np=1) == "failed"
    assert float(ds["time.t_end"]) == 0.02

    # per-run measurements over the same axes (what analysis/periods.py and
    # analysis/contact_angles.py build on)
    from analysis.load import measure_runs
    from analysis.periods import periods

    def two_particle_counts(scene, path):
        with h5py.File(path, "r") as f:
            return {"n": float(f.attrs["n_particles"]), "l0_run": float(f.attrs["l0"])}

    m = measure_runs(out, two_particle_counts, {"n": {"units": "1"}, "l0_run": {"units": "m"}})
    assert m.n.dims == ("l0", "np") and m.l0_run.attrs["units"] == "m"
    assert m.l0_run.sel(l0=0.0125, np=2) == 0.0125 and m.n.sel(l0=0.01, np=1) == ds.run_n_particles.sel(l0=0.01, np=1)
    assert np.isnan(m.n.sel(l0=-1.0)).all() and "must be > 0" in str(m.reason.sel(l0=-1.0, np=1).item())
    p = periods(out)
    assert np.isnan(p.period).all(), "a hydrostatic tank has no drop to oscillate"
    assert "not measurable: needs a circle/ellipse fluid" in str(p.reason.sel(l0=0.01, np=1).item())
    assert p.period.attrs["units"] == "s" and p.damping.attrs["units"] == "s-1"

    assert study_main([str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    recs = {r["id"]: r for r in report["records"]}
    assert set(recs) == set(states)
    for pid in good:
        r = recs[pid]
        assert r["state"] == "done" and abs(r["error"]) < 0.1 and r["reference"] > 900
        assert r["wall_s"] > 0 and r["particle_steps"] == r["n_particles"] * r["steps"] and r["ranks"] == int(pid[-1])
    assert recs["l0=-1_np=2"]["error"] is None and "must be > 0" in recs["l0=-1_np=2"]["reason"]
    md = (out / "report.md").read_text()
    assert "| l0 | np | measured | reference | error | wall s | particle-steps | ranks |" in md
    assert "`l0=-1_np=1` (failed): l0: must be > 0" in md
    for png in ("error_vs_l0.png", "error_vs_wall_s.png", "error_vs_particle_steps.png", "signals.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"
    print(f"tiny study end to end in {time.perf_counter() - t0:.1f} s")


@pytest.mark.slow
def test_a_run_that_fails_is_reported_with_its_reason(tmp_path):
    camp = _write(tmp_path, """
base = "jobs/hydrostatic.toml"
analysis = "hydrostatic"
np = 1
[[points]]
"pressure.max_it" = 1
"pressure.petsc_options.pc_type" = "jacobi"
[set]
l0 = 0.0125
"time.t_end" = 0.005
""")
    rc, log = _campaign(camp, "--out", tmp_path / "out")
    assert rc == 1
    assert "max_it=1_pc_type=jacobi: FAILED" in log and "pressure solve did not converge" in log
    rc, listing = _campaign(camp, "--out", tmp_path / "out", "--list")
    assert "0 done, 1 failed, 0 pending" in listing and "did not converge" in listing


class _Killed(BaseException):
    """Stands for the job dying mid-run (nothing catches it on the way)."""


@pytest.mark.slow
def test_killed_point_resumes_from_its_checkpoint(tmp_path, monkeypatch):
    from mpi4py import MPI

    from mpsmpi.runner import run
    from mpsmpi.scene import load_scene
    from mpsmpi.stepper import Simulation

    camp = _write(tmp_path, """
base = "jobs/hydrostatic.toml"
analysis = "hydrostatic"
np = 1
[axes]
l0 = [0.0125]
[set]
"time.t_end" = 0.02
"output.checkpoint_every" = 10
""")
    c = load_campaign(camp)
    point, out = c.points[0], tmp_path / "out" / f"{c.points[0].id}.h5"
    original = Simulation.step

    def step_or_die(self):
        if self.step_no == 25:
            raise _Killed()
        return original(self)

    with monkeypatch.context() as m:
        m.setattr(Simulation, "step", step_or_die)
        with pytest.raises(_Killed):
            run(load_scene(c.base, point.overrides), out, MPI.COMM_SELF, progress=False)
    part = out.with_name(out.name + ".part")
    with h5py.File(part, "a") as f:   # a SIGKILLed job never gets to mark its file failed
        f.attrs["status"] = "running"
    assert out.with_name(f"{point.id}.ckpt.h5").exists()

    rc, log = _campaign(camp, "--out", out.parent)
    assert rc == 0 and f"{point.id}: ok in" in log, log
    assert "--resume" in out.with_suffix(".log").read_text().splitlines()[0]
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "complete" and f.attrs["steps"] == 40
        assert list(f["observables/step"][:]) == list(range(1, 41)), "cut back to the checkpoint, then continued"


# ----------------------------------------------------------------------------- several points in one job


def _datasets(path):
    """Every dataset of a run file but the timings (they differ from run to run)."""
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda n, o: out.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None)
    return {k: v for k, v in out.items() if "/time_" not in k and not k.startswith("observables/wall_s")}


@pytest.mark.slow
def test_a_batch_job_runs_each_point_as_its_own_run(tmp_path):
    camp = _write(tmp_path, TINY)
    rc, log = _campaign(camp, "--out", tmp_path / "one")
    rc_b, log_b = _campaign(camp, "--out", tmp_path / "batch", "--batch", "4")
    print(log_b)
    assert rc == rc_b == 1, "the impossible point fails in both"
    assert "2 points in one job on 1 rank(s)" in log_b and "2 points in one job on 2 rank(s)" in log_b
    assert "4/6 done, 2 failed" in log_b and "running on" not in log_b, "no point needed a job of its own"
    one = json.loads((tmp_path / "one" / "status.json").read_text())["points"]
    batch = json.loads((tmp_path / "batch" / "status.json").read_text())["points"]
    assert [(p["id"], p["state"]) for p in one] == [(p["id"], p["state"]) for p in batch]
    for p in batch:
        if p["state"] != "done":
            continue
        a, b = _datasets(tmp_path / "one" / f"{p['id']}.h5"), _datasets(tmp_path / "batch" / f"{p['id']}.h5")
        assert a.keys() == b.keys()
        for k in a:
            assert np.array_equal(a[k], b[k]), f"{p['id']}: {k} differs between its own job and a batch job"
        with h5py.File(tmp_path / "batch" / f"{p['id']}.h5", "r") as f:
            assert f.attrs["ranks"] == p["np"]
        assert (tmp_path / "batch" / f"{p['id']}.log").read_text().count(" steps to t = ") == 1, "its own log"
    rc, log = _campaign(camp, "--out", tmp_path / "batch", "--batch", "4")
    assert log.count("done, skipped") == 4 and "points in one job" not in log


def _fake_batch_job(tmp_path, monkeypatch, body):
    """Replace the batch job by a script that writes the first point's start event, then runs ``body``."""
    import mpsmpi.harness.campaign as campaign

    script = tmp_path / "fake_job.py"
    script.write_text(f"""import json, sys, time
jobs = json.load(open(sys.argv[1]))
with open(jobs["results"], "a") as f:
    f.write(json.dumps({{"id": jobs["points"][0]["id"], "event": "start", "time": time.time()}}) + "\\n")
{body}
""")
    monkeypatch.setattr(campaign, "batch_command", lambda jobs_file, np_: [sys.executable, str(script), str(jobs_file)])


@pytest.mark.slow
def test_a_point_its_batch_job_did_not_end_runs_as_its_own_job(tmp_path, monkeypatch):
    import io

    from mpsmpi.harness.campaign import run_campaign

    _fake_batch_job(tmp_path, monkeypatch, "sys.exit(1)   # the job dies in its first point")
    c = load_campaign(_write(tmp_path, TINY.replace("np = [1, 2]", "np = [1]")))
    stream = io.StringIO()
    rc = run_campaign(c, tmp_path / "out", 1, stream=stream, batch=4)
    log = stream.getvalue()
    assert rc == 1 and "2/3 done, 1 failed" in log
    assert "the batch job ended (exit 1) before 2 of its points ended" in log
    assert log.count("running on 1 rank(s)") == 2, "both points the dead job left ran as jobs of their own"
    first = (tmp_path / "out" / "l0=0.0125_np=1.log").read_text()
    assert "of a batch job" in first.splitlines()[0] and " steps to t = " in first, "the batch attempt kept, then the run"


@pytest.mark.slow
def test_a_point_that_hangs_in_a_batch_job_times_out(tmp_path, monkeypatch):
    import io
    from dataclasses import replace

    from mpsmpi.harness.campaign import run_campaign

    _fake_batch_job(tmp_path, monkeypatch, "time.sleep(60)   # the first point hangs")
    c = load_campaign(_write(tmp_path, TINY.replace("l0 = [0.0125, 0.01, -1.0]", "l0 = [0.0125, 0.01]")
                             .replace("np = [1, 2]", "np = [1]")))
    t0 = time.perf_counter()
    stream = io.StringIO()
    rc = run_campaign(replace(c, timeout=2.0), tmp_path / "out", 1, stream=stream, batch=4)
    log = stream.getvalue()
    assert rc == 1 and "2 points in one job" in log
    assert "[1/2] l0=0.0125_np=1: FAILED in" in log and "timed out after 2 s (killed)" in log
    assert log.count("running on 1 rank(s)") == 1, "the point after the hung one runs as its own job"
    assert time.perf_counter() - t0 < 30, "the hung job was killed at the point's timeout"


@pytest.mark.slow
def test_a_batch_job_hung_before_its_first_point_is_killed(tmp_path, monkeypatch):
    import io
    from dataclasses import replace

    import mpsmpi.harness.campaign as campaign

    script = tmp_path / "hung_job.py"
    script.write_text("import time\ntime.sleep(60)   # hung in its start-up: no event\n")
    monkeypatch.setattr(campaign, "batch_command", lambda jobs_file, np_: [sys.executable, str(script)])
    c = load_campaign(_write(tmp_path, TINY.replace("np = [1, 2]", "np = [1]")))
    stream = io.StringIO()
    t0 = time.perf_counter()
    campaign.run_campaign(replace(c, timeout=2.0), tmp_path / "out", 1, stream=stream, batch=4)
    log = stream.getvalue()
    assert "the batch job ended (exit killed) before 2 of its points ended" in log
    assert time.perf_counter() - t0 < 40, "killed at the timeout, not after the job's 60 s"
    assert not list((tmp_path / "out").glob("batch-*.json*")), "the job's files are removed"
