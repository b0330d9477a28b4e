"""Checkpoint and restart.

A run killed with SIGKILL resumes (``mpsmpi run SCENE --resume``) from its
newest checkpoint and ends in exactly the state of an uninterrupted run on the
same rank count (bit-identical frames and observables); resumed on another
rank count it agrees within the pressure solver's tolerance (the 1-vs-2-rank
bound of test_parallel.py: positions < 1e-6 l0, pressure < 1e-5 of its
maximum). The kill tests launch real jobs (``mpirun -n 2`` for two ranks)
from a serial pytest; the MPI-marked tests checkpoint and restore in-process
under ``mpirun -n 2``.
"""
import os
import shutil
import signal
import subprocess
import time

import h5py
import numpy as np
import pytest
from mpi4py import MPI

from helpers import one_rank_checkpoint, scene_dict
from mpsmpi.checkpoint import (CheckpointError, checkpoint_path, read_checkpoint, restore, scene_changes,
                               write_checkpoint)
from mpsmpi.harness.launch import MPI_ENV, run_command
from mpsmpi.output import open_diagnostics, open_frames
from mpsmpi.runner import run
from mpsmpi.scene import load_scene, parse_scene
from mpsmpi.stepper import Simulation

SCENE = "jobs/hydrostatic.toml"
# 200 steps (dt = 5e-4 s), a checkpoint every 10, slabs rebalanced at step 50, 100, ...
OVERRIDES = {"l0": 0.01, "time.t_end": 0.1, "output.checkpoint_every": 10}
TIMING = ("wall_s", "time_")  # observables that are wall-clock timings, never reproducible


# ---------------------------------------------------------------------------- helpers


def _env():
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_COMM", "PMIX_", "OMPI_MCA_ess"))}
    return dict(env, **MPI_ENV)


def _launch(np_, out, extra=(), overrides=OVERRIDES, timeout=180):
    r = subprocess.run(run_command(SCENE, out, np_, overrides, extra), env=_env(), capture_output=True,
                       text=True, timeout=timeout)
    return r


def _descendants(pid):
    """Every live process below ``pid`` (from /proc), children first."""
    parent = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    stat = f.read()
            except OSError:
                continue
            parent[int(d)] = int(stat.rsplit(")", 1)[1].split()[1])
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out += kids
        todo += kids
    return out


def _kill_after_first_checkpoint(np_, out):
    """Start a run, SIGKILL it (mpirun and every rank) as soon as its first checkpoint exists."""
    ckpt = checkpoint_path(out)
    proc = subprocess.Popen(run_command(SCENE, out, np_, OVERRIDES), env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 120
    while not os.path.exists(ckpt):
        assert proc.poll() is None, f"run ended before its first checkpoint: {proc.stderr.read().decode()[-2000:]}"
        assert time.monotonic() < deadline
        time.sleep(0.002)
    tree = _descendants(proc.pid)
    for pid in tree + [proc.pid]:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    proc.wait(timeout=30)
    proc.stderr.close()
    for pid in tree:  # the ranks too are gone before anyone touches their files
        for _ in range(500):
            if not os.path.exists(f"/proc/{pid}") or open(f"/proc/{pid}/stat").read().split()[2] == "Z":
                break
            time.sleep(0.01)
    assert proc.returncode == -signal.SIGKILL
    assert not os.path.exists(out), "the run completed before it was killed"
    assert os.path.exists(str(out) + ".part")
    with h5py.File(ckpt, "r") as f:
        assert f.attrs["step"] > 0 and f.attrs["ranks"] == np_
        return int(f.attrs["step"])


def _copy_run(src, dst):
    """The unfinished run file and the checkpoint of ``src`` under the name ``dst``."""
    shutil.copy(str(src) + ".part", str(dst) + ".part")
    shutil.copy(checkpoint_path(src), checkpoint_path(dst))


def _file(path):
    return path if os.path.exists(path) else str(path) + ".part"


def _assert_same_run(a, b):
    """Two run files hold bit-identical frames and observables (timings aside)."""
    fa, fb = open_frames(a), open_frames(b)
    assert np.array_equal(fa.step.values, fb.step.values)
    assert np.array_equal(fa.time.values, fb.time.values)
    assert np.array_equal(fa.id.values, fb.id.values)
    for v in ("position", "velocity", "pressure"):
        assert np.array_equal(fa[v].values, fb[v].values), v
    with h5py.File(_file(a), "r") as f:
        walls = "wall" in f["particles"]
    if walls:
        wa, wb = open_frames(a, "wall"), open_frames(b, "wall")
        assert np.array_equal(wa.pressure.values, wb.pressure.values)
    da, db = open_diagnostics(a), open_diagnostics(b)
    assert np.array_equal(da.step.values, db.step.values)
    assert np.array_equal(da.time.values, db.time.values)
    for k in da.data_vars:
        if not k.startswith(TIMING):
            assert np.array_equal(da[k].values, db[k].values, equal_nan=True), k


def _assert_close_run(a, b, l0):
    """The last frames agree within the 1-vs-N-rank tolerance."""
    fa, fb = open_frames(a), open_frames(b)
    assert np.array_equal(fa.step.values, fb.step.values) and np.array_equal(fa.id.values, fb.id.values)
    dx = np.abs(fa.position.values[-1] - fb.position.values[-1]).max() / l0
    p = fa.pressure.values[-1]
    dp = np.abs(p - fb.pressure.values[-1]).max() / max(np.abs(p).max(), 1e-300)
    assert dx < 1e-6 and dp < 1e-5, (dx, dp)


# ---------------------------------------------------------------------------- kill -9, then --resume


@pytest.fixture(scope="module")
def jobs(tmp_path_factory):
    """Uninterrupted runs and killed runs on 1 and 2 ranks (the killed ones are copied before use)."""
    d = tmp_path_factory.mktemp("kill")
    out = {}
    for np_ in (1, 2):
        ref = d / f"ref{np_}.h5"
        r = _launch(np_, ref)
        assert r.returncode == 0, r.stderr[-3000:]
        killed = d / f"killed{np_}.h5"
        step = _kill_after_first_checkpoint(np_, killed)
        out[np_] = (ref, killed, step)
    return out


@pytest.mark.parametrize("np_", [1, 2])
@pytest.mark.slow
def test_sigkill_then_resume_is_bit_identical(jobs, tmp_path, np_):
    ref, killed, step = jobs[np_]
    out = tmp_path / "resumed.h5"
    _copy_run(killed, out)
    r = _launch(np_, out, ["--resume"])
    assert r.returncode == 0, r.stderr[-3000:]
    assert os.path.exists(out) and not os.path.exists(checkpoint_path(out))
    _assert_same_run(ref, out)
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "complete"
        assert f'"step": {step}' in f.attrs["resumes"]


@pytest.mark.parametrize("np_from, np_to", [(1, 2)])  # 2 -> 1: test_checkpoint_of_2_ranks_resumes_on_1
@pytest.mark.slow
def test_resume_on_another_rank_count(jobs, tmp_path, np_from, np_to):
    ref, killed, _ = jobs[np_from]
    out = tmp_path / "resumed.h5"
    _copy_run(killed, out)
    r = _launch(np_to, out, ["--resume"])
    assert r.returncode == 0, r.stderr[-3000:]
    _assert_close_run(jobs[np_to][0], out, OVERRIDES["l0"])
    _assert_close_run(ref, out, OVERRIDES["l0"])


# ---------------------------------------------------------------------------- in-process


class _Crash(BaseException):
    """Stands for the process dying: not an Exception, nothing catches it on the way."""


def _crash_at(monkeypatch, step):
    original = Simulation.step

    def step_or_crash(self):
        if self.step_no == step:
            raise _Crash()
        return original(self)

    monkeypatch.setattr(Simulation, "step", step_or_crash)


def _scene(**over):
    return load_scene(SCENE, {**OVERRIDES, "time.t_end": 0.04, **over})


def _interrupted(monkeypatch, path, comm, step=25, **over):
    with monkeypatch.context() as m:
        _crash_at(m, step)
        with pytest.raises(_Crash):
            run(_scene(**over), path, comm, progress=False)
    comm.Barrier()


def _interrupt_and_resume_matches(monkeypatch, d, comm, over=None):
    over = over or {}
    ref, out = d / "ref.h5", d / "run.h5"
    run(_scene(**over), ref, comm, progress=False)
    _interrupted(monkeypatch, out, comm, **over)
    ckpt = read_checkpoint(checkpoint_path(out), comm)
    assert ckpt.step == 20 and ckpt.ranks == comm.size
    if comm.rank == 0:
        with h5py.File(str(out) + ".part", "r") as f:
            assert f.attrs["status"] == "failed" and "_Crash" in f.attrs["reason"]
            assert f["observables/step"][-1] == 25  # beyond the checkpoint: cut back on resume
    sim, _ = run(_scene(**over), out, comm, progress=False, resume=True)
    assert sim.step_no == 80
    if comm.rank == 0:
        _assert_same_run(ref, out)
    comm.Barrier()


# with preconditioner reuse the run sets up afresh (and re-sorts) right after each
# checkpoint, as the resumed run does at its first step
REUSE = {"pressure.preconditioner_reuse_steps": 7}
# with a kept neighbour list the run builds its list right after each checkpoint, as the
# resumed run does at its first step
KEEP = {"kernel.keep_skin": 0.3}


@pytest.mark.parametrize("over", [{}, REUSE, KEEP], ids=["plain", "reuse", "keep"])
@pytest.mark.slow
def test_interrupted_run_resumes_bit_identical(monkeypatch, tmp_path, over):
    _interrupt_and_resume_matches(monkeypatch, tmp_path, MPI.COMM_SELF, over)


@pytest.mark.mpi(min_size=2)
@pytest.mark.parametrize("over", [{}, REUSE, KEEP], ids=["plain", "reuse", "keep"])
@pytest.mark.slow
def test_interrupted_run_resumes_bit_identical_mpi(monkeypatch, mpi_tmp_path, over):
    _interrupt_and_resume_matches(monkeypatch, mpi_tmp_path, MPI.COMM_WORLD, over)


@pytest.mark.mpi(min_size=2)
@pytest.mark.slow
def test_checkpoint_of_2_ranks_resumes_on_1(monkeypatch, mpi_tmp_path):
    comm = MPI.COMM_WORLD
    d = mpi_tmp_path
    run(_scene(), d / "ref.h5", comm, progress=False)
    _interrupted(monkeypatch, d / "run.h5", comm)
    if comm.rank == 0:
        _copy_run(d / "run.h5", d / "one.h5")
        sim, _ = run(_scene(), d / "one.h5", MPI.COMM_SELF, progress=False, resume=True)
        assert sim.step_no == 80
        _assert_close_run(d / "ref.h5", d / "one.h5", OVERRIDES["l0"])
    comm.Barrier()


@pytest.mark.mpi(min_size=2)
def test_restore_repartitions_for_the_current_rank_count(mpi_tmp_path):
    """A checkpoint written by 1 rank restores onto 2: every particle owned once, by its slab."""
    comm = MPI.COMM_WORLD
    sc = _scene()
    path = mpi_tmp_path / "one.ckpt.h5"
    one_rank_checkpoint(sc, path, comm)
    sim = Simulation(sc, comm)
    restore(sim, read_checkpoint(path, comm))
    gids = np.concatenate(comm.allgather(sim.parts.gid))
    assert np.array_equal(np.sort(gids), np.arange(sim.n_total))
    owner = np.searchsorted(sim.decomposition.edges, sim.parts.pos[:, 0], side="right") - 1
    assert np.all(owner == comm.rank) and np.all(np.diff(sim.parts.gid) > 0)
    assert sim.step_no == 1 and sim.t > 0
    sim.step()  # and it steps on
    sim.ppe.destroy()


# ---------------------------------------------------------------------------- file and scene checks


def test_checkpoint_write_is_atomic(monkeypatch, tmp_path):
    sim = Simulation(_scene(), MPI.COMM_SELF)
    path = tmp_path / "x.ckpt.h5"
    write_checkpoint(path, sim, frames=1, next_frame=0.02, last_frame_step=0, wall_s=0.0)
    before = path.read_bytes()
    sim.step()

    def broken(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", broken)  # fails after the temporary file is written
    with pytest.raises(OSError):
        write_checkpoint(path, sim, frames=1, next_frame=0.02, last_frame_step=0, wall_s=0.0)
    assert path.read_bytes() == before and not os.path.exists(str(path) + ".tmp")
    assert read_checkpoint(path, MPI.COMM_SELF).step == 0
    sim.ppe.destroy()


def test_checkpoint_holds_the_whole_state(tmp_path):
    sim = Simulation(_scene(), MPI.COMM_SELF)
    for _ in range(3):
        sim.step()
    path = tmp_path / "x.ckpt.h5"
    write_checkpoint(path, sim, frames=2, next_frame=0.02, last_frame_step=3, wall_s=1.5)
    ck = read_checkpoint(path, MPI.COMM_SELF)
    assert (ck.step, ck.time, ck.frames, ck.last_frame_step, ck.ranks) == (3, sim.t, 2, 3, 1)
    assert np.array_equal(ck.rows, sim.parts.sorted_by_gid().pack())  # pressure (the PPE's guess) included
    assert scene_changes(ck.scene_data, sim.scene) == [] and ck.scene_text == sim.scene.text
    sim.ppe.destroy()


def test_default_cadence_and_a_complete_run_keeps_no_checkpoint(tmp_path):
    assert parse_scene(scene_dict()).output.checkpoint_every == 500
    sc = _scene(**{"output.checkpoint_every": 7})
    run(sc, tmp_path / "a.h5", MPI.COMM_SELF, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.h5", "a.xdmf"]


def test_resume_refuses_another_scene_but_accepts_a_new_end_time(monkeypatch, tmp_path):
    out = tmp_path / "run.h5"
    _interrupted(monkeypatch, out, MPI.COMM_SELF)
    with pytest.raises(CheckpointError, match="l0"):
        run(_scene(l0=0.0125), out, MPI.COMM_SELF, progress=False, resume=True)
    with pytest.raises(CheckpointError, match="gravity.g"):
        run(_scene(**{"gravity.g": [0.0, -1.0]}), out, MPI.COMM_SELF, progress=False, resume=True)
    sim, _ = run(_scene(**{"time.t_end": 0.05}), out, MPI.COMM_SELF, progress=False, resume=True)
    assert sim.step_no == 100
    with h5py.File(out, "r") as f:
        assert f.attrs["resume_changes"] == "time.t_end" and f.attrs["status"] == "complete"


def test_a_file_of_an_older_version_without_a_newer_observable_resumes(monkeypatch, tmp_path):
    """A run file written before an observable existed (here: the stepper's
    ``ppe_detached`` left out of the first run) resumes; the file keeps its
    own set of observables."""
    import mpsmpi.runner as runner

    out = tmp_path / "run.h5"
    with monkeypatch.context() as m:
        real = runner.Simulation.step

        def step_without(sim):
            dt = real(sim)
            sim.diag.pop("ppe_detached", None)
            return dt
        m.setattr(runner.Simulation, "step", step_without)
        _interrupted(monkeypatch, out, MPI.COMM_SELF)
    sim, _ = run(_scene(), out, MPI.COMM_SELF, progress=False, resume=True)
    assert sim.step_no == 80
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "complete" and "ppe_detached" not in f["observables"]
        assert f["observables/step"][-1] == 80


def test_resume_errors_exit_2_with_one_line(monkeypatch, tmp_path, capsys):
    from mpsmpi.cli import main

    base = ["run", SCENE, "--quiet"] + [f"--set={k}={v}" for k, v in OVERRIDES.items()]
    base += ["--set=time.t_end=0.01"]
    out = tmp_path / "x.h5"
    assert main(base + ["-o", str(out), "--resume"]) == 2  # no checkpoint
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no checkpoint" in err[0] and str(out).replace(".h5", ".ckpt.h5") in err[0]
    assert main(base + ["-o", str(out)]) == 0
    capsys.readouterr()
    assert main(base + ["-o", str(out), "--resume"]) == 2  # already complete
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "already complete" in err[0]
    _interrupted(monkeypatch, tmp_path / "y.h5", MPI.COMM_SELF, step=15, **{"time.t_end": 0.01})
    os.remove(tmp_path / "y.h5.part")
    assert main(base + ["-o", str(tmp_path / "y.h5"), "--resume"]) == 2  # checkpoint without its run file
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "y.h5.part" in err[0] and "missing" in err[0]
