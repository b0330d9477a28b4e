"""Several runs in one MPI job: the start-up is paid once, each run keeps its own files.

Every ``mpsmpi run`` pays a start-up before its first step: the interpreter,
numba's import and the loading of its cached kernels, PETSc's import (about
1.5 s of CPU for a small drop, journal/performance.md "Session 24"). A study of
small drops pays it per point, which at R/l0 = 10 is a third of the point.
``mpsmpi campaign --batch N`` therefore hands up to N pending points of the
same rank count to one job of this module, which runs them one after another
in the same processes, exactly as ``mpsmpi run`` would (the same entry point,
:func:`mpsmpi.cli.main`): one result file, checkpoint and log per point.

The job reads a JSON file ``{"results": path, "points": [{"id", "args", "log"},
...]}`` (``args`` is the argv of ``mpsmpi run``) and appends one JSON line per
event to ``results`` (rank 0): ``{"id", "event": "start", "time"}`` before a
point and ``{"id", "event": "end", "rc", "wall_s", "time"}`` after it. The driver
(:mod:`mpsmpi.harness.campaign`, through :func:`mpsmpi.harness.launch.read_events`;
the job's argv is :func:`mpsmpi.harness.launch.batch_command`) reads the lines
while the job runs, to time a point out and to report it as soon as it ends; a point the job never ended
(the job died or was killed) is run again as its own job.

Every rank's output (Python's and C's: file descriptors 1 and 2) goes to the
running point's log.
"""
from __future__ import annotations

import contextlib
import json
import os
import sys
import time
import traceback
from pathlib import Path


@contextlib.contextmanager
def _output_to(log):
    """Send this process's stdout and stderr (file descriptors 1 and 2) to ``log`` (appended)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for f in (fd, *saved):
            os.close(f)


def run_points(jobs_file) -> int:
    """Run every point of ``jobs_file`` in turn; returns 0 if every run returned 0, else 1."""
    from mpi4py import MPI

    from ..cli import main as cli_main

    # what ``mpsmpi run`` imports lazily, before the first point's clock starts: its wall is then its run's,
    # as every later point's (the numba kernels still load at their first call, ~0.5 s in the first point)
    import petsc4py

    petsc4py.init([sys.argv[0]])      # as ``mpsmpi run`` without --petsc (a campaign passes none)
    from .. import pressure_poisson, runner, stepper  # noqa: F401

    jobs = json.loads(Path(jobs_file).read_text())
    rank = MPI.COMM_WORLD.Get_rank()

    def event(**kw):
        if rank == 0:
            with open(jobs["results"], "a") as f:
                f.write(json.dumps(kw) + "\n")

    worst = 0
    for job in jobs["points"]:
        event(id=job["id"], event="start", time=time.time())
        t0 = time.perf_counter()
        with _output_to(job["log"]):
            try:
                rc = cli_main(job["args"])
            except Exception:  # a bug of one run must not cost the others their runs
                traceback.print_exc()
                print(f"error: {traceback.format_exc().strip().splitlines()[-1]}", file=sys.stderr)
                rc = 1
        event(id=job["id"], event="end", rc=rc, wall_s=time.perf_counter() - t0, time=time.time())
        worst = max(worst, 1 if rc else 0)
    return worst


if __name__ == "__main__":
    sys.exit(run_points(sys.argv[1]))
