"""Checkpoints: the whole state of a run in one HDF5 file, so it can resume.

``results/x.h5`` has its checkpoint beside it as ``results/x.ckpt.h5``
(:func:`checkpoint_path`). The runner writes one every
``[output] checkpoint_every`` steps (default 500, 0 turns it off) and one of
the last good state when a run fails; a completed run deletes its checkpoint.
Each write goes to ``x.ckpt.h5.tmp`` first and is moved over the old file with
``os.replace``, so a crash at any moment leaves either the previous or the new
checkpoint, never a torn one.

Layout (SI units)::

    /                  attrs: format = "mpsmpi-checkpoint", version, step, time (s),
                       ranks (rank count that wrote it), dim, n_particles,
                       frames (frames in the run file up to this step),
                       next_frame (s, time of the next periodic frame),
                       last_frame_step (step of the last frame written),
                       wall_s (wall clock spent so far), reason ("periodic" | why it
                       failed), scene (TOML text), scene_data (the validated scene
                       as JSON, overrides included), mpsmpi_version, created
    /particles/gid       (n,) int64, ascending; every array below in this order
    /particles/kind      (n,) int8
    /particles/position  (n, dim) m
    /particles/velocity  (n, dim) m/s
    /particles/pressure  (n,) Pa (the PPE's initial guess of the next step)
    /particles/normal    (n, dim) wall normals
    /particles/surface   (n,) int8, 1 where the last step's PPE had the particle on the free
                         surface (the memory of ``[surface] beta_leave``; absent in older
                         checkpoints: read as 0)
    /particles/layer     (n,) m, the strained surface layer's thickness, only when an effect keeps
                         it (``interface_curvature = "strained_layer"``; absent: not kept)
    /edges               (ranks + 1,) slab edges in use when written (slabs)
    /boxes               (ranks, 2, dim) every rank's box, lo then hi (m; bisection)

The state is written *between* steps, after the run file was flushed up to
``step``, so the run file holds at least everything up to the checkpoint and
resuming truncates it back to exactly that (``RunWriter(..., resume=...)``).

Resuming on the rank count that wrote the checkpoint, with the same
``[parallel] decomposition``, reuses the stored slab edges or boxes, so every
rank owns the same particles in the same order as in the uninterrupted run
and the continuation is bit-identical. On another rank count, or with the
other decomposition (a resumable change), the particles are decomposed
afresh (:func:`restore`); the result then agrees within the PPE's
tolerance, as any 1-vs-N-rank run does.

Every function here is collective over the simulation's communicator; rank 0
alone touches the file and its errors are raised on every rank.
"""
from __future__ import annotations

import dataclasses
import datetime
import json
import os
from dataclasses import dataclass

import h5py
import numpy as np

from .parallel.exchange import alltoallv_rows
from .particles import Particles

FORMAT = "mpsmpi-checkpoint"
VERSION = 1

# Scene keys that may differ between a checkpoint and the scene it resumes
# with: they change how the run goes on (time step, end time, solver
# tolerance, limits), not what is simulated. Anything else is refused.
RESUMABLE_CHANGES = ("time.", "pressure.rtol", "pressure.max_it", "pressure.petsc_options",
                     "output.progress_every", "output.checkpoint_every", "output.dir",
                     "parallel.decomposition")

#: the datasets a decomposition may store (``state()``), whichever it is
DECOMPOSITION_DATASETS = ("edges", "boxes")


class CheckpointError(RuntimeError):
    """A checkpoint is missing, unreadable or does not fit the scene."""


def checkpoint_path(result_path) -> str:
    """``results/x.h5`` -> ``results/x.ckpt.h5``."""
    p = os.fspath(result_path)
    stem = p[:-3] if p.endswith(".h5") else p
    return stem + ".ckpt.h5"


@dataclass
class Checkpoint:
    """A checkpoint read back: metadata on every rank, particle rows on rank 0 only."""

    step: int
    time: float
    ranks: int
    dim: int
    n_particles: int
    frames: int
    next_frame: float
    last_frame_step: int
    wall_s: float
    reason: str
    scene_text: str
    scene_data: dict
    decomposition: dict      # the stored decomposition datasets by name ("edges" or "boxes")
    rows: np.ndarray | None  # (n, Particles.columns(dim, layer_kept)) as Particles.pack, sorted by gid; rank 0 only
    layer_kept: bool = False  # the rows carry /particles/layer


# ---------------------------------------------------------------------------- scene identity


def scene_data(scene) -> dict:
    """The validated scene as plain JSON data (path and text left out)."""
    d = dataclasses.asdict(scene)
    d.pop("path", None)
    d.pop("text", None)
    return json.loads(json.dumps(d, default=str))


def _flatten(value, prefix=""):
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else k))
        return out
    return {prefix: value}


def scene_changes(stored: dict, scene) -> list[str]:
    """Dotted keys whose values differ between a stored scene and ``scene``."""
    a, b = _flatten(stored), _flatten(scene_data(scene))
    return sorted(k for k in set(a) | set(b) if a.get(k, "<unset>") != b.get(k, "<unset>"))


def check_scene(ckpt: Checkpoint, scene, path) -> list[str]:
    """Raise CheckpointError if ``scene`` is not the checkpoint's scene up to
    :data:`RESUMABLE_CHANGES`; returns the (allowed) changed keys."""
    changed = scene_changes(ckpt.scene_data, scene)
    refused = [k for k in changed if not k.startswith(RESUMABLE_CHANGES)]
    if refused:
        raise CheckpointError(f"{path}: cannot resume: the scene differs from the checkpoint's at "
                              f"{', '.join(refused[:5])} (only time.*, pressure solver tolerances and "
                              f"output cadences may change)")
    if ckpt.dim != scene.dim:
        raise CheckpointError(f"{path}: cannot resume: checkpoint is {ckpt.dim}D, the scene {scene.dim}D")
    return changed


# ---------------------------------------------------------------------------- collective plumbing


def _on_root(comm, action):
    """Run ``action`` on rank 0; its exception (as a builtin type) is raised on every rank."""
    error, result = None, None
    if comm.Get_rank() == 0:
        try:
            result = action()
        except Exception as exc:  # re-raised below, on all ranks
            error = exc
    if comm.Get_size() > 1:
        summary = None
        if error is not None:
            kind = type(error)
            portable = kind if kind in (OSError, PermissionError, FileNotFoundError, IsADirectoryError,
                                        NotADirectoryError, ValueError, KeyError) else CheckpointError
            summary = (portable, str(error))
        summary = comm.bcast(summary, root=0)
        if summary is not None and error is None:
            raise summary[0](summary[1])
    if error is not None:
        raise error
    return result


def _gather_rows(comm, rows):
    """Every rank's rows, concatenated on rank 0 (None elsewhere)."""
    if comm.Get_size() == 1:
        return rows
    counts = np.array(comm.allgather(len(rows)), np.int64)
    m = rows.shape[1]
    if comm.Get_rank() == 0:
        out = np.empty((int(counts.sum()), m))
        comm.Gatherv(np.ascontiguousarray(rows), [out, counts * m], root=0)
        return out
    comm.Gatherv(np.ascontiguousarray(rows), None, root=0)
    return None


# ---------------------------------------------------------------------------- write


def write_checkpoint(path, sim, *, frames: int, next_frame: float, last_frame_step: int, wall_s: float,
                     reason: str = "periodic",
                     parts: Particles | None = None, t: float | None = None, step: int | None = None,
                     decomposition=None) -> str:
    """Write the state of ``sim`` (or the one given by ``parts``/``t``/``step``/``decomposition``)
    atomically to ``path``. Collective; returns ``path``."""
    comm = sim.comm
    parts = sim.parts if parts is None else parts
    t = sim.t if t is None else t
    step = sim.step_no if step is None else step
    layout = (sim.decomposition if decomposition is None else decomposition).state()
    d = sim.scene.dim
    rows = _gather_rows(comm, parts.pack())
    path = os.fspath(path)
    scene = sim.scene

    def write():
        from . import __version__

        order = np.argsort(rows[:, 2 * d + 2], kind="stable")
        p = Particles.unpack(rows[order], d)
        tmp = path + ".tmp"
        try:
            with h5py.File(tmp, "w") as f:
                a = f.attrs
                a["format"] = FORMAT
                a["version"] = VERSION
                a["step"] = int(step)
                a["time"] = float(t)
                a["ranks"] = comm.Get_size()
                a["dim"] = d
                a["n_particles"] = p.n
                a["frames"] = int(frames)
                a["next_frame"] = float(next_frame)
                a["last_frame_step"] = int(last_frame_step)
                a["wall_s"] = float(wall_s)
                a["reason"] = reason
                a["scene"] = scene.text
                a["scene_data"] = json.dumps(scene_data(scene), sort_keys=True)
                a["mpsmpi_version"] = str(__version__)
                a["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
                g = f.create_group("particles")
                g["gid"] = p.gid
                g["kind"] = p.kind
                g["position"] = p.pos
                g["velocity"] = p.vel
                g["pressure"] = p.pressure
                g["normal"] = p.normal
                g["surface"] = p.surface.astype(np.int8)
                if p.layer is not None:
                    g["layer"] = p.layer
                for name, data in layout.items():
                    f[name] = data
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.remove(tmp)
            raise

    _on_root(comm, write)
    return path


# ---------------------------------------------------------------------------- read, restore


def read_checkpoint(path, comm) -> Checkpoint:
    """Read a checkpoint (collective): metadata everywhere, rows on rank 0."""
    path = os.fspath(path)

    def read():
        if not os.path.exists(path):
            raise CheckpointError(f"{path}: no checkpoint to resume from")
        try:
            with h5py.File(path, "r") as f:
                a = f.attrs
                if a.get("format") != FORMAT:
                    raise CheckpointError(f"{path}: not an mpsmpi checkpoint")
                if int(a["version"]) != VERSION:
                    raise CheckpointError(f"{path}: checkpoint version {int(a['version'])}, expected {VERSION}")
                d = int(a["dim"])
                g = f["particles"]
                p = Particles(pos=g["position"][:], vel=g["velocity"][:], pressure=g["pressure"][:],
                              kind=g["kind"][:], gid=g["gid"][:], normal=g["normal"][:],
                              surface=g["surface"][:] > 0 if "surface" in g else None,
                              layer=g["layer"][:] if "layer" in g else None)
                meta = dict(step=int(a["step"]), time=float(a["time"]), ranks=int(a["ranks"]), dim=d,
                            n_particles=int(a["n_particles"]), frames=int(a["frames"]),
                            next_frame=float(a["next_frame"]), last_frame_step=int(a["last_frame_step"]),
                            wall_s=float(a["wall_s"]), reason=str(a["reason"]),
                            scene_text=str(a["scene"]), scene_data=json.loads(a["scene_data"]),
                            decomposition={k: np.asarray(f[k][:], float) for k in DECOMPOSITION_DATASETS
                                           if k in f}, layer_kept="layer" in g)
        except (OSError, KeyError, ValueError) as e:
            raise CheckpointError(f"{path}: unreadable checkpoint: {e}") from None
        if p.n != meta["n_particles"]:
            raise CheckpointError(f"{path}: holds {p.n} particles, its header says {meta['n_particles']}")
        return meta, p.pack()

    out = _on_root(comm, read)
    meta, rows = out if comm.Get_rank() == 0 else (None, None)
    if comm.Get_size() > 1:
        meta = comm.bcast(meta, root=0)
    return Checkpoint(rows=rows, **meta)


def restore(sim, ckpt: Checkpoint) -> None:
    """Put the checkpoint's state into ``sim`` (collective): particles, t, step_no, decomposition.

    On the rank count that wrote it, with the same decomposition, the stored
    slab edges or boxes are reused (a bit-identical continuation); otherwise
    ``sim.decomposition`` is rebalanced from the particle positions. Each
    rank gets the particles of its region, sorted by global id, as after a
    migration.
    """
    comm = sim.comm
    size, d = comm.Get_size(), sim.scene.dim
    if ckpt.n_particles != sim.n_total:
        raise CheckpointError(f"checkpoint holds {ckpt.n_particles} particles, the scene makes {sim.n_total}")
    rows = ckpt.rows if comm.Get_rank() == 0 else np.zeros((0, Particles.columns(d, ckpt.layer_kept)))
    layout = sim.decomposition
    # every rank takes the same branch: ckpt is the same everywhere (broadcast by read_checkpoint)
    if not (ckpt.ranks == size and layout.load(ckpt.decomposition)):
        layout.rebalance(rows[:, :d], rows[:, 2 * d + 1])
    if size > 1:
        dest = layout.owner(rows[:, :d])
        order = np.argsort(dest, kind="stable")
        rows, _ = alltoallv_rows(comm, rows[order], np.bincount(dest, minlength=size))
    sim.parts = Particles.unpack(rows, d).sorted_by_gid()
    sim.t = ckpt.time
    sim.step_no = ckpt.step
