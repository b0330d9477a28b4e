"""Launch ``mpsmpi run`` as its own ``mpirun -n NP`` job (validation, benchmarks, studies), or several
runs as one batch job (``mpsmpi campaign --batch``)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1", "OMP_NUM_THREADS": "1",
           "OMPI_MCA_btl": "^tcp", "OMPI_MCA_rmaps_base_oversubscribe": "1"}


def _toml_value(v):
    return json.dumps(v) if not isinstance(v, bool) else ("true" if v else "false")


def run_arguments(scene, out, overrides=None, extra=()):
    """The arguments of ``mpsmpi run`` for one run; overrides map dotted keys to Python values."""
    args = ["run", str(scene), "-o", str(out), "--quiet"]
    for k, v in (overrides or {}).items():
        args += ["--set", f"{k}={_toml_value(v)}"]
    return args + list(extra)


def python_command(python_args, np_=2):
    """The argv of ``python python_args`` as a job of ``np_`` ranks (mpirun only above one)."""
    cmd = [sys.executable, *python_args]
    return ["mpirun", "-n", str(np_), "--oversubscribe"] + cmd if np_ > 1 else cmd


def run_command(scene, out, np_=2, overrides=None, extra=()):
    """The argv of one run; overrides map dotted keys to Python values."""
    return python_command(["-m", "mpi4py", "-m", "mpsmpi", *run_arguments(scene, out, overrides, extra)], np_)


def batch_command(jobs_file, np_: int) -> list[str]:
    """The argv of a batch job (:mod:`mpsmpi.harness.batch`) over ``jobs_file`` on ``np_`` ranks."""
    return python_command(["-m", "mpi4py", "-m", "mpsmpi.harness.batch", str(jobs_file)], np_)


def read_events(results) -> list[dict]:
    """The events a batch job (:mod:`mpsmpi.harness.batch`) has written so far (a line still being
    written is skipped)."""
    try:
        lines = Path(results).read_text().splitlines()
    except FileNotFoundError:
        return []
    out = []
    for ln in lines:
        try:
            out.append(json.loads(ln))
        except json.JSONDecodeError:
            continue
    return out


def run_scene(scene, out, np_=2, overrides=None, extra=(), timeout=None, log=None):
    """Run one scene to completion; returns (returncode, wall seconds, stderr tail)."""
    # a child mpirun must not believe it runs inside this process's MPI job
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_", "PMIX_", "PRTE_"))}
    env.update(MPI_ENV)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    r = subprocess.run(run_command(scene, out, np_, overrides, extra), env=env, capture_output=True, text=True,
                       timeout=timeout)
    wall = time.perf_counter() - t0
    if log is not None:
        Path(log).write_text(r.stdout + r.stderr)
    lines = (r.stderr or "").strip().splitlines()
    # under mpirun the job's own one-line error is followed by MPI_ABORT chatter
    errors = [ln for ln in lines if ln.startswith("error:")]
    tail = errors[-1] if errors else "\n".join(lines[-5:])
    return r.returncode, wall, tail
