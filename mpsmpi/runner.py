"""Run a scene to its end time: the step loop, its output and what happens when it fails.

After every step the loop asks the output handlers (mpsmpi.handlers: frames,
diagnostics, checkpoints, progress) in turn whether they are due.

A run that diverges stops cleanly (the last good state kept, the run file
readable and marked failed); a run that was killed resumes from its newest
checkpoint (``run(..., resume=True)``, mpsmpi.checkpoint). See :func:`run`.
"""
from __future__ import annotations

import contextlib
import os
import resource
import struct
import sys
import tempfile
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mpi4py import MPI

from .checkpoint import CheckpointError, check_scene, checkpoint_path, read_checkpoint, restore, write_checkpoint
from .handlers import Checkpoints, Frames, Observables, Progress, RunClock, write_due
from .kernels import FLUID
from .output import _SERIES_CHUNK, RunWriter
from .parallel.watchdog import CLEANUP_TIMEOUT_S, abort_unless_done
from .particles import Particles
from .pressure_poisson import PPESolveError
from .stepper import DivergenceError, Simulation

UNITS = {"dt": "s", "ppe_iterations": "1", "ppe_residual": "1", "kinetic_energy": "J/m^(3-d)", "n_fluid": "1",
         "n_surface": "1", "pnd_interior_mean": "1", "max_speed": "m/s", "collisions": "1", "shifted_distance": "m",
         "ppe_detached": "1",
         # the strained surface layer (surface_tension.interface_curvature = "strained_layer")
         "layer_joins": "1", "layer_leaves": "1", "layer_rows": "1", "layer_sum": "m", "layer_sq_sum": "m^2",
         "x_max": "m", "x_min": "m", "y_max": "m", "y_min": "m", "z_max": "m", "z_min": "m",
         "wall_s": "s", "surface_energy": "J/m^(3-d)", "centroid_x": "m", "centroid_y": "m", "centroid_z": "m",
         "inertia_xx": "m^2", "inertia_yy": "m^2", "inertia_zz": "m^2", "deformation": "1",
         # the kinetic energy each stage of the step added (stepper.py docstring)
         "work_explicit": "J/m^(3-d)", "work_pressure": "J/m^(3-d)", "work_corrections": "J/m^(3-d)"}


def default_output_path(scene):
    return Path(scene.output.dir) / f"{scene.name}.h5"


class OutputError(RuntimeError):
    """Writing the run file or a checkpoint failed mid-run (disk full, permissions): exit code 1.

    ``poisoned`` is true when an HDF5 write really failed: the HDF5 library
    then holds a file it can neither flush nor close, and its exit handler
    may crash the process, so the command line leaves without running it.
    """

    poisoned = False


class OutputDirError(OutputError):
    """The output location cannot be written before the run starts: exit code 2 (bad input)."""


# Free space kept in reserve in the output directory (besides 4 frames and 4
# checkpoints): below it the run stops before writing, with everything intact.
RESERVE_BYTES = 16 * 2 ** 20


class _WriteFailed(Exception):
    def __init__(self, what, error):
        super().__init__(f"{what}: {_one_line(error)}")
        self.what, self.error = what, error


class _DiskNearlyFull(Exception):
    pass


@dataclass
class _Good:
    """The last state known to be good, kept before each step (cheap: one copy of the owned rows)."""

    parts: Particles
    t: float
    step: int
    decomposition: object    # a copy of the simulation's slabs or boxes (mpsmpi.parallel.decomposition)
    frames: int
    next_frame: float
    last_frame_step: int


def run(scene, out_path=None, comm=None, overwrite=False, petsc_args=(), progress=True, max_steps=None,
        stream=sys.stdout, resume=False, cleanup_timeout=CLEANUP_TIMEOUT_S):
    """Run ``scene``; returns (simulation, path). Collective over ``comm``.

    Every ``output.checkpoint_every`` steps the state goes to the checkpoint
    beside ``out_path`` (mpsmpi.checkpoint); ``resume=True`` continues from
    it, appending to the unfinished ``.part`` file (on any rank count).

    Failures, on every rank alike:

    * a step that diverges (NaN/inf, a particle outside the domain, a fluid
      particle faster than ``time.max_speed``, a time step below
      ``time.dt_min``) raises DivergenceError; a pressure solve that does
      not converge raises PPESolveError. The message says what, where
      (particle ids and positions), the step, the time and the stage; the
      last good state is written as a frame and as a checkpoint, and the
      ``.part`` file is closed readable with status "failed" and the reason;
    * an output directory that cannot be written raises OutputDirError before
      anything runs; a write failing mid-run raises OutputError, frames
      already written stay readable. When free space falls below what a few
      more frames and checkpoints need, the run stops *before* writing
      (OutputError, with a checkpoint, resumable once space is freed);
    * an existing result raises FileExistsError unless ``overwrite``; a
      missing or unfitting checkpoint raises CheckpointError;
    * any other exception (a bug, MemoryError, an error inside a PETSc
      set-up) may have hit one rank only while the others wait in a
      collective call: the file is closed as failed if every rank arrives
      at the clean-up within ``cleanup_timeout`` seconds, else the job is
      aborted (mpsmpi.parallel.watchdog) rather than left hanging.
    """
    comm = comm or MPI.COMM_WORLD
    rank = comm.Get_rank()
    out_path = Path(out_path) if out_path else default_output_path(scene)
    ckpt_path = checkpoint_path(out_path)
    _quiet_hdf5_dealloc_errors()
    _check_output(comm, out_path, overwrite, resume)
    ckpt = read_checkpoint(ckpt_path, comm) if resume else None
    changes = check_scene(ckpt, scene, ckpt_path) if ckpt else []
    sim = Simulation(scene, comm, petsc_args)
    try:
        if ckpt:
            restore(sim, ckpt)
        elif scene.relaxed_start is not None:
            from .relaxed_start import relax

            sim.start_attrs = relax(sim, stream if progress and rank == 0 else None)
        out = _Output(sim, out_path, ckpt_path, overwrite, ckpt, changes)
    except BaseException as exc:
        with abort_unless_done(comm, f"{type(exc).__name__}: {_one_line(exc)}", cleanup_timeout):
            comm.Barrier()
        sim.ppe.destroy()
        raise

    clock = RunClock(_time.perf_counter() - (ckpt.wall_s if ckpt else 0.0))
    wall0 = clock.start
    t_end = scene.time.t_end
    # asked in this order after every step
    handlers = (out.frames, Observables(out, clock), Checkpoints(out, scene.output.checkpoint_every, clock),
                Progress(scene, stream, clock, enabled=progress and rank == 0))
    if ckpt and progress and rank == 0:
        note = f" (changed: {', '.join(changes)})" if changes else ""
        print(f"[{scene.name}] resuming from {ckpt_path}: step {ckpt.step}, t = {ckpt.time:.4e} s, "
              f"written on {ckpt.ranks} rank(s), now {comm.Get_size()}{note}", file=stream, flush=True)
    good = None
    try:
        if not ckpt:
            out.frames.write(sim)
        while sim.t < t_end - 1e-12 * t_end:
            if max_steps is not None and sim.step_no >= max_steps:
                break
            good = out.snapshot(sim)
            sim.step()
            _check_limits(sim)
            clock.output_start = _time.perf_counter()
            write_due(handlers, sim)
        if out.frames.final_due(sim):
            out.frames.write(sim)
        out.complete(sim, clock.wall_s())
    except (DivergenceError, PPESolveError) as exc:
        raise _stop_diverged(exc, out, sim, good, wall0) from exc
    except _DiskNearlyFull as exc:
        raise out.stop_disk_full(sim, good, str(exc), wall0) from None
    except _WriteFailed as exc:
        raise out.stop_write_failed(sim, exc, wall0) from exc.error
    except BaseException as exc:
        reason = f"{type(exc).__name__}: {_one_line(exc)}"
        # the collective close must not wait forever for ranks the error did not hit
        with abort_unless_done(comm, reason, cleanup_timeout):
            comm.Barrier()
        out.close_failed(sim, wall0, reason)
        raise
    finally:
        sim.ppe.destroy()
    return sim, out_path


def _one_line(exc) -> str:
    return " ".join(str(exc).split())


# ---------------------------------------------------------------------------- output


def _free_bytes(directory, files=()) -> int:
    """Bytes this process may still write in ``directory``: the free space,
    or less if a file-size limit (``ulimit -f``) is nearer for ``files``."""
    st = os.statvfs(directory)
    free = st.f_bavail * st.f_frsize
    soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    if soft != resource.RLIM_INFINITY:
        biggest = max([os.path.getsize(f) for f in files if os.path.exists(f)] + [0])
        free = min(free, soft - biggest)
    return free


class _Output:
    """The run file and the checkpoint of one run: their guarded writes (the
    free-space guard), the frame handler (whose bookkeeping a checkpoint
    keeps), and what to keep when the run stops (collective)."""

    def __init__(self, sim, out_path, ckpt_path, overwrite, ckpt, changes):
        scene, comm = sim.scene, sim.comm
        self.comm, self.out_path, self.ckpt_path = comm, Path(out_path), ckpt_path
        units = dict(UNITS)
        for stage in sim.stage_names():
            units[f"time_{stage}"] = "s"
        attrs = {"name": scene.name, "effects": ",".join(scene.effects), "l0": scene.l0,
                 "n_particles": sim.n_total, "n_fluid": sim.n_fluid_total}
        if changes:
            attrs["resume_changes"] = ",".join(changes)
        attrs.update(getattr(sim, "start_attrs", {}))   # what a relaxed start left (mpsmpi/relaxed_start.py)
        if ckpt and comm.Get_rank() == 0:
            _repair_truncated_hdf5(str(out_path) + ".part")  # left so by a write that failed (disk full)
        try:
            self.writer = RunWriter(str(out_path), dim=scene.dim, scene_text=scene.text, scene_path=scene.path,
                                    petsc_options=sim.ppe.options, observable_units=units, comm=comm,
                                    overwrite=overwrite, attrs=attrs,
                                    resume={"step": ckpt.step, "frames": ckpt.frames} if ckpt else None)
        except FileExistsError:
            raise
        except (OSError, RuntimeError, ValueError) as exc:
            if ckpt:
                raise CheckpointError(_one_line(exc)) from exc
            if isinstance(exc, ValueError):
                raise
            raise OutputDirError(f"{out_path}: cannot create the run file: {_one_line(exc)}") from exc
        self.frames = (Frames(self, scene.output.every, ckpt.next_frame, ckpt.last_frame_step) if ckpt
                       else Frames(self, scene.output.every))
        d, n = scene.dim, sim.n_total
        reserve = os.environ.get("MPSMPI_OUTPUT_RESERVE")
        # 4 frames, 4 checkpoints, two new chunks of every observable, and the reserve
        self.reserve = (4 * n * ((2 * d + 1) + Particles.columns(d)) * 8 + 2 * len(units) * _SERIES_CHUNK * 8
                        + (int(reserve) if reserve else RESERVE_BYTES))

    def snapshot(self, sim) -> _Good:
        return _Good(sim.parts.copy(), sim.t, sim.step_no, sim.decomposition.copy(), self.writer.frames,
                     self.frames.next_time, self.frames.last_step)

    # -- guarded writes
    def _io(self, what, action):
        try:
            return action()
        except (OSError, RuntimeError) as exc:
            if isinstance(exc, (DivergenceError, PPESolveError)):
                raise
            raise _WriteFailed(what, exc) from exc

    def _guard(self):
        """Stop before a write that may not fit (HDF5 cannot survive a full disk mid-write)."""
        free = None
        if self.comm.Get_rank() == 0:
            with contextlib.suppress(OSError):
                free = _free_bytes(self.out_path.parent, (self.writer.part_path, self.ckpt_path))
        if self.comm.Get_size() > 1:
            free = self.comm.bcast(free, root=0)
        if free is not None and free < self.reserve:
            raise _DiskNearlyFull(f"only {max(free, 0) / 2 ** 20:.2f} MiB may still be written in "
                                  f"{str(self.out_path.parent)!r}, below the {self.reserve / 2 ** 20:.2f} MiB "
                                  f"kept in reserve")

    def frame(self, sim, guard=True):
        """Write the state in ``sim`` as a frame (the frame handler's write; it keeps the bookkeeping)."""
        if guard:
            self._guard()
        p = sim.parts
        self._io(f"writing a frame to {self.writer.part_path}",
                 lambda: self.writer.write_frame(sim.step_no, sim.t, p.gid, p.kind, p.pos, p.vel, p.pressure))

    def checkpoint(self, sim, wall_s, reason="periodic", guard=True, frames=None, next_frame=None,
                   last_frame_step=None):
        """Checkpoint the state in ``sim``; the frame bookkeeping defaults to the current one."""
        if guard:
            self._guard()
        # the run file first, so it always holds everything up to the checkpoint
        self._io(f"flushing {self.writer.part_path}", self.writer.flush)
        self._io(f"writing the checkpoint {self.ckpt_path}",
                 lambda: write_checkpoint(
                     self.ckpt_path, sim, frames=self.writer.frames if frames is None else frames,
                     next_frame=self.frames.next_time if next_frame is None else next_frame,
                     last_frame_step=self.frames.last_step if last_frame_step is None else last_frame_step,
                     wall_s=wall_s, reason=reason))

    def keep_good(self, sim, good, wall_s, reason, as_frame):
        """Put the last good state back into ``sim`` and checkpoint it (and, with
        ``as_frame``, write it as the last frame unless it is one already)."""
        sim.parts, sim.t, sim.step_no, sim.decomposition = (good.parts, good.t, good.step,
                                                             good.decomposition.copy())
        frames, last = good.frames, good.last_frame_step
        if as_frame and good.last_frame_step != good.step:
            self.frames.write(sim, guard=False)
            frames, last = self.writer.frames, good.step
        self.checkpoint(sim, wall_s, reason=reason, guard=False, frames=frames, next_frame=good.next_frame,
                        last_frame_step=last)
        return frames > good.frames

    def complete(self, sim, wall_s):
        w = self.writer
        self._io(f"finishing {w.part_path}", lambda: (w.set_attr("wall_s", wall_s), w.set_attr("steps", sim.step_no),
                                                    w.set_attr("t_end", sim.t), w.close(status="complete")))
        if self.comm.Get_rank() == 0:  # a complete run needs no checkpoint
            for p in (self.ckpt_path, self.ckpt_path + ".tmp"):
                with contextlib.suppress(OSError):
                    os.remove(p)

    # -- stopping
    def close_failed(self, sim, wall0, reason):
        """Close the run file as failed; a second failure (a full disk) must not hide the first."""
        w = self.writer
        with contextlib.suppress(Exception):
            w.set_attr("wall_s", _time.perf_counter() - wall0)
            w.set_attr("steps", sim.step_no)
        with contextlib.suppress(Exception):
            w.close(status="failed", reason=reason)

    def stop_disk_full(self, sim, good, why, wall0):
        """Space ran low before a write: checkpoint the last good state (the
        reserve is for that), close the run file and stop."""
        message = f"stopped at step {sim.step_no} (t = {sim.t:.6g} s) before writing: {why}"
        try:
            if good is None:
                raise _WriteFailed("no step was made", RuntimeError("nothing to keep"))
            self.keep_good(sim, good, _time.perf_counter() - wall0, reason=message, as_frame=False)
            message += (f"; {self.writer.part_path} and the checkpoint {self.ckpt_path} (step {good.step}) are "
                        f"intact: free some space and continue with --resume")
        except (_WriteFailed, _DiskNearlyFull) as exc:
            message += f"; no checkpoint written: {exc}"
        self.close_failed(sim, wall0, f"OutputError: {message}")
        return OutputError(message)

    def stop_write_failed(self, sim, exc, wall0):
        """A write failed: close what can be closed, make the run file readable again."""
        message = f"{exc} (at step {sim.step_no}, t = {sim.t:.6g} s)"
        self.close_failed(sim, wall0, f"OutputError: {message}")
        have = None
        if self.comm.Get_rank() == 0:
            _repair_truncated_hdf5(self.writer.part_path)
            have = os.path.exists(self.ckpt_path)
        if self.comm.Get_size() > 1:
            have = self.comm.bcast(have, root=0)
        message += f"; the run file {self.writer.part_path} may have lost its last frame"
        if have:
            message += f"; the checkpoint {self.ckpt_path} is from before"
        err = OutputError(message)
        err.poisoned = True
        return err


def _quiet_hdf5_dealloc_errors():
    """After a failed HDF5 write (disk full), h5py reports every object it can
    no longer release as an 'Exception ignored' traceback, a screenful per
    failure; the run's one error line says it all. Installed once per process
    (sys.unraisablehook), it drops only those reports from h5py."""
    previous, previous_except = sys.unraisablehook, sys.excepthook
    if getattr(previous, "_mpsmpi_quiet", False):
        return

    def from_h5py_dealloc(tb):
        while tb is not None:
            code = tb.tb_frame.f_code
            if code.co_name.endswith("__dealloc__") and "h5py" in code.co_filename:
                return True
            tb = tb.tb_next
        return False

    def hook(unraisable):
        if "h5py" not in str(unraisable.object):
            previous(unraisable)

    def excepthook(kind, value, tb):  # Cython prints the traceback of such a report this way first
        if not from_h5py_dealloc(tb):
            previous_except(kind, value, tb)

    hook._mpsmpi_quiet = True
    sys.unraisablehook = hook
    sys.excepthook = excepthook


def _repair_truncated_hdf5(path) -> bool:
    """Best effort after a failed write: HDF5 may have recorded an end of file
    beyond what reached the disk ("truncated file" on open). Extending the
    file (sparsely, so it needs no free space) to the recorded end makes it
    open again; frames flushed before the failure are intact, the one being
    written may read as zeros. Done when the write fails and again before a
    resume. Only superblock versions 0 and 1 (h5py's default) are handled."""
    try:
        with open(path, "rb") as f:
            head = f.read(64)
        if head[:8] != b"\x89HDF\r\n\x1a\n" or head[8] not in (0, 1) or head[13] != 8:
            return False
        at = 40 if head[8] == 0 else 44  # base, free-space, EOF addresses follow the fixed header
        stored_eof = struct.unpack("<Q", head[at:at + 8])[0]
        if stored_eof > os.path.getsize(path) and stored_eof < 2 ** 50:
            os.truncate(path, stored_eof)
            return True
    except OSError:
        pass
    return False


def _check_output(comm, out_path: Path, overwrite: bool, resume: bool) -> None:
    """Before anything runs (collective): the output directory exists or can be
    made and is writable, and an existing result is not silently replaced."""

    def check():
        d = out_path.parent
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            return "dir", f"{out_path}: cannot create the output directory {str(d)!r}: {e.strerror or e}"
        if not d.is_dir():
            return "dir", f"{out_path}: the output directory {str(d)!r} is not a directory"
        try:
            fd, probe = tempfile.mkstemp(dir=d, prefix=".mpsmpi-write-test-")
            os.close(fd)
            os.remove(probe)
        except OSError as e:
            return "dir", f"{out_path}: the output directory {str(d)!r} is not writable: {e.strerror or e}"
        if out_path.exists():
            if resume:
                return "exists", f"{out_path}: the run is already complete; there is nothing to resume"
            if not overwrite:
                return "exists", f"{out_path}: already exists; pass --overwrite to replace it"
        return None

    problem = check() if comm.Get_rank() == 0 else None
    if comm.Get_size() > 1:
        problem = comm.bcast(problem, root=0)
    if problem:
        kind, message = problem
        raise (OutputDirError if kind == "dir" else FileExistsError)(message)


# ---------------------------------------------------------------------------- divergence


def _check_limits(sim):
    """The runner's own divergence tests after a step: ``time.max_speed`` and
    ``time.dt_min`` (the values in ``sim.diag`` are global, so every rank agrees)."""
    tc = sim.scene.time
    limit = tc.max_speed
    if limit is not None and sim.diag.get("max_speed", 0.0) > limit:
        p = sim.parts
        speed = np.sqrt((p.vel ** 2).sum(axis=1))
        sel = np.nonzero((p.kind == FLUID) & (speed > limit))[0]
        n = len(sel)
        top = sel[np.argsort(-speed[sel], kind="stable")[:3]]
        local = [(float(speed[i]), int(p.gid[i]), np.round(p.pos[i], 6).tolist()) for i in top]
        if sim.size > 1:
            n = sim.comm.allreduce(n)
            local = [x for r in sim.comm.allgather(local) for x in r]
        local.sort(key=lambda x: -x[0])
        where = "; ".join(f"id {g} at {pos} ({v:.4g} m/s)" for v, g, pos in local[:3])
        err = DivergenceError(f"step {sim.step_no} (t = {sim.t:.6g} s): {n} fluid particles faster than "
                              f"time.max_speed = {limit:g} m/s: {where}")
        err.stage = "speed_check"
        raise err
    if tc.dt_min > 0 and sim.diag.get("dt", np.inf) < tc.dt_min and sim.t < tc.t_end * (1 - 1e-12):
        err = DivergenceError(f"step {sim.step_no} (t = {sim.t:.6g} s): time step {sim.diag['dt']:.3g} s fell "
                              f"below time.dt_min = {tc.dt_min:g} s")
        err.stage = "time_step"
        raise err


# stage of a failure from the function Simulation.step was in (names as in Simulation.stage_names)
_STAGE_OF_CALL = {"migrate": "migrate", "time_step": "time_step", "gather": "halo", "refresh_halo": "halo",
                  "halo_values": "halo", "build_neighbour_list": "neighbour", "number_density": "surface_detection",
                  "_surface_flags": "surface_detection", "_solve_pressure": "ppe_assembly",
                  "gradient_scalar": "pressure_gradient", "_diagnostics": "diagnostics"}
_STAGE_TEXT = {"diagnostics": "end-of-step check of the new positions and velocities",
               "speed_check": "speed check after the step", "time_step": "time-step control",
               "ppe_solve": "PETSc KSP solve of the pressure Poisson equation"}


def _stage_of(exc) -> str:
    """Which stage of the step raised ``exc`` (from the traceback)."""
    if getattr(exc, "stage", None):
        return exc.stage
    if isinstance(exc, PPESolveError):
        return "ppe_solve"
    tb, in_step = exc.__traceback__, False
    while tb is not None:
        code, local = tb.tb_frame.f_code, tb.tb_frame.f_locals
        if in_step:
            owner = local.get("self")
            if code.co_name in ("accelerate", "correct", "dt_limit") and hasattr(owner, "name"):
                return f"effect_{owner.name}"
            if code.co_name == "__init__" and type(owner).__name__ == "HaloPlan":
                return "halo"
            return _STAGE_OF_CALL.get(code.co_name, code.co_name)
        in_step = code.co_name == "step" and isinstance(local.get("self"), Simulation)
        tb = tb.tb_next
    return "step"


def _fastest(sim, parts):
    """'id N at [x, y] (|u| m/s)' of the fastest fluid particle in ``parts`` (collective)."""
    f = parts.kind == FLUID
    best = (-1.0, -1, [])
    if f.any():
        speed = np.where(f, np.sqrt((parts.vel ** 2).sum(axis=1)), -1.0)
        i = int(np.argmax(speed))
        best = (float(speed[i]), int(parts.gid[i]), np.round(parts.pos[i], 6).tolist())
    if sim.size > 1:
        best = max(sim.comm.allgather(best), key=lambda x: (x[0], -x[1]))
    return f"id {best[1]} at {best[2]} ({best[0]:.4g} m/s)" if best[1] >= 0 else "no fluid particles"


def _stop_diverged(exc, out, sim, good, wall0):
    """Report a diverged step and keep the last good state (collective); returns the exception to raise."""
    stage = _stage_of(exc)
    stage_text = f"{stage} ({_STAGE_TEXT[stage]})" if stage in _STAGE_TEXT else stage
    what = _one_line(exc)
    if good is None:  # before the first step (cannot happen today: only a step raises these)
        message = f"{what} [stage: {stage_text}]"
    else:
        if not what.startswith("step "):
            what = (f"step {good.step + 1} (t = {good.t:.6g} s + dt): {what}; fastest particle of the last good "
                    f"state: {_fastest(sim, good.parts)}")
        message = f"{what} [stage: {stage_text}]"
        # keep the last good state: as the last frame (unless it is one already) and as a checkpoint
        try:
            out.keep_good(sim, good, _time.perf_counter() - wall0, reason=f"last good state before: {message}",
                          as_frame=True)
            message += (f"; last good state (step {good.step}, t = {good.t:.6g} s) kept as the last frame and in "
                        f"{out.ckpt_path}")
        except (_WriteFailed, _DiskNearlyFull) as e:
            message += f"; could not keep the last good state: {e}"
    out.close_failed(sim, wall0, f"{type(exc).__name__}: {message}")
    err = type(exc)(message)
    err.stage, err.step, err.time = stage, (good.step + 1 if good else sim.step_no), (good.t if good else sim.t)
    return err
