"""``make bench``: time the MPS step against its pressure-solve floor, on 1 and NP ranks
(a benchmark, not a test).

Cases (``CASES``): the 2D dam break at about 1e4, 1e5 (and, with ``--big``,
1e6) particles on 1 and NP ranks; the 3D dam break (jobs/3d/dam_break.toml) at
about 1e5 particles on 1 and NP ranks; at about 1e5 particles on NP ranks a
zero-g droplet without surface tension, with CSF and with the pair potential,
the same droplet with the MPH pressure without and with the attraction
(issue 25: the records' configuration, ``cases.ATTRACTION_MPH``), and a
sessile drop under gravity without and with surface tension + wetting;
the CSF drop of the surface-tension studies at R/l0 = 20 and 40 (1.3e3 and
5e3 particles) on 1 and NP ranks.

Every case runs as its own ``mpirun -n R`` job (``--worker``): it builds the
scene, takes ``WARMUP`` steps (JIT loading, first AMG set-up), then times
``steps`` steps of ``Simulation.step`` (the whole MPS step: migration, halo,
neighbours, effects, PPE assembly and solve, correction, diagnostics; no
output, frames are off). Then, in the same process, the **PPE floor**: the
last step's assembled pressure system (same matrix, right-hand side, ranks
and PETSc options as the scene, the solver's defaults, the scene's rtol)
solved by a fresh KSP from the step's own initial guess (the previous
step's pressure), timing set-up + solve (the matrix creation is not
counted), median of ``floor_reps`` repetitions; and beside it issue 6's
**zero-guess floor**: the same system by CG + BoomerAMG with the options of
that time (``ZERO_GUESS_FLOOR_OPTIONS``) from a zero guess.

Start-up (``startup_s``): wall seconds from the driver launching the case's
process (or its mpirun) to the end of the first step (all ranks), with its
parts in ``startup_parts_s``. Numba's cache is warm once any run of the same
code has compiled it; the first run after a change of a kernel reads high.

Memory (``bytes_per_particle``): the peak resident set size (VmHWM from
/proc/self/status, reset after the warm-up) during the timed steps minus the resident size before the
scene was built (imports done), summed over ranks, per particle; so it counts
the particle arrays, neighbour lists, PETSc matrix and AMG hierarchy and the
JIT code, not the interpreter and libraries (``rss_total_bytes_per_particle``
counts everything).

Writes ``results/bench/summary.json``: a JSON list of records, each with a
``record`` key:

* ``case``: case, scene, particles, ranks, steps, us_per_particle_step,
  ppe_floor_us_per_particle, ratio_to_floor (step / floor; wall clock),
  ppe_floor_zero_guess_us_per_particle (ms, cpu_ms), ratio_to_zero_guess_floor,
  startup_s, startup_parts_s, the
  same in CPU time of the slowest rank (step_cpu_ms, ppe_floor_cpu_ms,
  ratio_to_floor_cpu: less disturbed by other jobs), ppe_iterations_mean,
  floor_iterations_mean, stage_ms (mean ms per step of each stage, the
  slowest rank), stage_cpu_ms (the same in the thread's CPU time),
  bytes_per_particle, rss_total_bytes_per_particle;
* ``scaling`` (per case run on 1 and NP ranks): speedup and efficiency of
  the step and of the floor;
* ``growth``: us_per_particle_step of the largest dam break over the smallest;
* ``overhead``: added cost of surface tension / wetting over the same scene
  without it (same ranks, same run; the attraction over the same scene with
  the same MPH pressure), with the 30 % target, and in CPU time
  (``added_cost_cpu``); the MPH pressure over the MPS one and the attraction's
  whole configuration over the MPS scene are reported without a target
  (``REPORTED_OVERHEAD``);
* ``targets``: the targets of issues 6 and 27, each with its measured value,
  whether met and its ``issue``;
* ``meta``: command, date, load average before and after, host CPU count.

Timings on a shared machine are noisy: compare ratios within one run.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from .cases import ATTRACTION_MPH
from .launch import MPI_ENV

OUT = Path("results/bench")
WARMUP = 3
# the MPH pressure's keys of the attraction configuration (the rest are the effect's)
MPH_PRESSURE = {k: v for k, v in ATTRACTION_MPH.items() if k.startswith("pressure.")}

# name: scene, overrides, tables removed, group; l0 chosen for the particle count in the name
CASES = {
    "dam_break_1e4": ("jobs/dam_break.toml", {"l0": 0.0015}, (), "size"),
    "dam_break_1e5": ("jobs/dam_break.toml", {"l0": 0.0004}, (), "size"),
    "dam_break_1e6": ("jobs/dam_break.toml", {"l0": 0.00012}, (), "big"),
    # the CSF drop of the surface-tension studies (R = 1 mm) at R/l0 = 20 (1 264 particles) and 40 (5 024)
    "droplet_csf_1e3": ("jobs/droplet_oscillation.toml", {"l0": 5.0e-5, "surface_tension.model": "csf"}, (), "small"),
    "droplet_csf_5e3": ("jobs/droplet_oscillation.toml", {"l0": 2.5e-5, "surface_tension.model": "csf"}, (), "small"),
    # 3D: 16 240 fluid particles in a tank of 88 528 wall and dummy particles (104 768 in all)
    "dam_break_3d_1e5": ("jobs/3d/dam_break.toml", {"l0": 0.0035}, (), "3d"),
    "droplet_1e5": ("jobs/droplet_oscillation.toml", {"l0": 5.6e-6}, ("surface_tension",), "surface"),
    "droplet_csf_1e5": ("jobs/droplet_oscillation.toml", {"l0": 5.6e-6, "surface_tension.model": "csf"}, (),
                        "surface"),
    "droplet_potential_1e5": ("jobs/droplet_oscillation.toml",
                              {"l0": 5.6e-6, "surface_tension.model": "potential"}, (), "surface"),
    # issue 25: the attraction with the MPH pressure it is balanced by (cases.ATTRACTION_MPH, the records'
    # configuration), against the same scene and pressure without surface tension: the effect's own cost. Both
    # at one dt: the MPH system (Lambda^-1 + (dt/rho) B B^T) depends on dt, and the attraction's capillary limit
    # (3.10e-7 s here) halves the step the scene takes without it (6.27e-7 s); at those two dt the MPH solve
    # cost 373 ms (CPU) without the effect and 47 ms with it, and the step with the effect read -18 % in CPU
    "droplet_mph_1e5": ("jobs/droplet_oscillation.toml", {"l0": 5.6e-6, "time.dt_max": 3.0e-7, **MPH_PRESSURE},
                        ("surface_tension",), "surface"),
    "droplet_attraction_1e5": ("jobs/droplet_oscillation.toml", {"l0": 5.6e-6, "time.dt_max": 3.0e-7,
                                                                 **ATTRACTION_MPH}, (), "surface"),
    # the scene's particle shifting is left out of both: the overhead is surface tension + wetting's alone
    "sessile_1e5": ("jobs/wetting_spread.toml", {"l0": 4.0e-6}, ("surface_tension", "wetting", "shifting"), "surface"),
    "sessile_wetting_1e5": ("jobs/wetting_spread.toml", {"l0": 4.0e-6}, ("shifting",), "surface"),
}
# the cases of the per-particle-step growth curve (the 2D dam break at each size)
GROWTH_GROUPS = ("size", "big")
# surface-tension case -> the same scene without it
BASELINE = {"droplet_csf_1e5": "droplet_1e5", "droplet_potential_1e5": "droplet_1e5",
            "sessile_wetting_1e5": "sessile_1e5", "droplet_attraction_1e5": "droplet_mph_1e5"}
# (case, baseline) pairs whose added cost is reported without a target: the MPH pressure over the MPS one, and
# the attraction's whole configuration (effect + MPH pressure) over the MPS scene without surface tension
REPORTED_OVERHEAD = (("droplet_mph_1e5", "droplet_1e5"), ("droplet_attraction_1e5", "droplet_1e5"))
TARGETS = {"ratio_to_floor": 2.0, "growth": 1.3, "efficiency": 0.85, "overhead": 0.30}
# issue 27: step / (new) floor at 1e3-1e4 and at 1e5-1e6 particles (split at SMALL_N); the step at
# 1e5 on 1 rank against issue 6's zero-guess floor; growth of step / floor 1e4 -> 1e6; start-up
# (launch to the end of the first step) of the cases up to STARTUP_N particles
TARGETS_27 = {"ratio_small": 1.5, "ratio_large": 1.3, "step_vs_zero_guess_floor": 0.7, "ratio_growth": 1.1,
              "startup_s": 1.0}
SMALL_N, STARTUP_N = 3e4, 3e4


# ---------------------------------------------------------------------- worker (inside mpirun)
def _status_bytes(key):
    """VmRSS / VmHWM of this process (bytes), from /proc/self/status."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    return 0


def _reset_peak_rss():
    """Start a new VmHWM window (Linux >= 4.0: write 5 to clear_refs); False if not allowed."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def build_scene(scene_path, overrides, drop=()):
    """The scene file with dotted ``overrides`` set and top-level tables ``drop`` removed."""
    from ..scene import parse_scene, read_toml, set_dotted

    data, text = read_toml(scene_path)
    for k, v in overrides.items():
        data = set_dotted(data, k, v)
    for k in drop:
        data.pop(k, None)
    return parse_scene(data, str(scene_path), text)


# The PPE floor of issue 6 ("zero guess"): CG + BoomerAMG with the defaults of that time
# (l1-Gauss-Seidel down / backward up; in 3D HMIS, one aggressive level, ext+i, P_max 4), a
# fresh KSP and a zero initial guess every solve. Fixed here so that the old floor stays
# comparable after the solver's defaults change (issue 27 reports the new step beside it).
ZERO_GUESS_FLOOR_OPTIONS = (("ksp_type", "cg"), ("pc_type", "hypre"), ("pc_hypre_type", "boomeramg"),
                            ("pc_hypre_boomeramg_relax_type_down", "l1-Gauss-Seidel"),
                            ("pc_hypre_boomeramg_relax_type_up", "backward-l1-Gauss-Seidel"))
ZERO_GUESS_FLOOR_OPTIONS_3D = (("pc_hypre_boomeramg_coarsen_type", "HMIS"), ("pc_hypre_boomeramg_agg_nl", "1"),
                               ("pc_hypre_boomeramg_interp_type", "ext+i"), ("pc_hypre_boomeramg_P_max", "4"))


def zero_guess_floor_options(dim):
    return ZERO_GUESS_FLOOR_OPTIONS + (ZERO_GUESS_FLOOR_OPTIONS_3D if dim == 3 else ())


def ppe_floor(comm, system, pressure, reps, dim=2, guess=None, defaults=None):
    """Seconds of the set-up + solve of ``system`` = (indptr, indices, data, rhs)
    by a fresh KSP each time, with the scene's options over ``defaults`` (None:
    the solver's defaults of dimension ``dim``), from ``guess`` (this rank's
    rows; None: zero): (median seconds, mean iterations). The matrix creation
    is not counted."""
    from petsc4py import PETSc

    from ..pressure_poisson import PressureSolver

    indptr, cols, vals, rhs = system[:4]
    solver = PressureSolver(comm, pressure.petsc_options, pressure.rtol, pressure.max_it, dim=dim,
                            defaults=defaults)
    n = len(rhs)
    A = PETSc.Mat().createAIJ(size=((n, None), (n, None)), csr=(indptr, cols, vals), comm=comm)
    A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
    A.assemble()
    b = A.createVecLeft()
    x = A.createVecRight()
    b.array[:] = rhs
    times, its = [], []
    for _ in range(reps):
        solver.renew_ksp()
        if guess is None:
            x.set(0.0)
        else:
            x.array[:] = guess
        comm.Barrier()
        t0 = time.perf_counter()
        solver.ksp.setOperators(A)
        solver.ksp.solve(b, x)
        comm.Barrier()
        times.append(time.perf_counter() - t0)
        its.append(solver.ksp.getIterationNumber())
        if solver.ksp.getConvergedReason() < 0:
            raise RuntimeError(f"PPE floor solve did not converge (reason {solver.ksp.getConvergedReason()})")
    solver.destroy()
    A.destroy(); b.destroy(); x.destroy()
    return statistics.median(times), float(np.mean(its))


def measure_case(comm, case, scene_path, overrides, drop, steps, warmup=WARMUP, floor_reps=3, launched_at=None):
    """Time one case on ``comm``; returns the ``case`` record (on every rank).
    ``launched_at``: the wall-clock time (``time.time()``) the driver started
    this process (or its mpirun) at; the record's ``startup_s`` is the wall time
    from then to the end of the first step (None without it)."""
    t_enter = time.time()
    from mpi4py import MPI
    from petsc4py import PETSc  # noqa: F401  (loaded before the baseline, like the stepper)

    from ..stepper import Simulation

    rss0 = _status_bytes("VmRSS")
    t_import = time.time()
    scene = build_scene(scene_path, overrides, drop)
    sim = Simulation(scene, comm)
    sim.ppe.keep_system = True
    comm.Barrier()
    t_built = time.time()
    try:
        sim.step()
        comm.Barrier()
        t_first = time.time()
        for _ in range(warmup - 1):
            sim.step()
        stage_s = dict.fromkeys(sim.stage_names(), 0.0)
        stage_cpu = dict.fromkeys(sim.stage_names(), 0.0)
        its = []
        # the peak over the timed steps only (not the start-up, which builds every particle on every rank)
        peak_window = "timed steps" if _reset_peak_rss() else "whole run"
        comm.Barrier()
        t0 = time.perf_counter()
        c0 = time.process_time()
        for _ in range(steps):
            sim.step()
            for k, v in sim.timers.items():
                stage_s[k] = stage_s.get(k, 0.0) + v
            for k, v in sim.cpu_timers.items():
                stage_cpu[k] = stage_cpu.get(k, 0.0) + v
            its.append(sim.diag["ppe_iterations"])
        comm.Barrier()
        step_s = (time.perf_counter() - t0) / steps
        step_cpu = (time.process_time() - c0) / steps
        hwm = _status_bytes("VmHWM")
        rss_end = _status_bytes("VmRSS")
        # the floor: the last step's system solved as the step solves it (the solver's
        # defaults, from the step's own initial guess, the previous pressure), set up afresh
        system = sim.ppe.last_system
        c0 = time.process_time()
        floor_s, floor_its = ppe_floor(comm, system, scene.pressure, floor_reps, scene.dim, guess=system[4],
                                       defaults=sim.ppe.method.defaults(scene.dim))
        floor_cpu = (time.process_time() - c0) / floor_reps
        # ... and issue 6's floor: zero guess, the BoomerAMG options of that time
        c0 = time.process_time()
        zero_s, zero_its = ppe_floor(comm, system, scene.pressure, floor_reps, scene.dim,
                                     defaults=zero_guess_floor_options(scene.dim))
        zero_cpu = (time.process_time() - c0) / floor_reps
    finally:
        sim.ppe.destroy()
    names = list(stage_s)
    worst = np.array([stage_s[k] for k in names] + [stage_cpu.get(k, 0.0) for k in names])
    if comm.Get_size() > 1:
        comm.Allreduce(MPI.IN_PLACE, worst, op=MPI.MAX)
    worst, worst_cpu = worst[:len(names)], worst[len(names):]
    cpu = np.array([step_cpu, floor_cpu, zero_cpu])
    if comm.Get_size() > 1:
        comm.Allreduce(MPI.IN_PLACE, cpu, op=MPI.MAX)
    mem = np.array([hwm - rss0, max(hwm, rss_end)], float)
    if comm.Get_size() > 1:
        comm.Allreduce(MPI.IN_PLACE, mem, op=MPI.SUM)
    n = sim.n_total
    return {"record": "case", "case": case, "scene": str(scene_path), "particles": int(n),
            "ranks": comm.Get_size(), "steps": steps,
            "us_per_particle_step": step_s / n * 1e6, "step_ms": step_s * 1e3,
            "ppe_floor_us_per_particle": floor_s / n * 1e6, "ppe_floor_ms": floor_s * 1e3,
            "ratio_to_floor": step_s / floor_s,
            # CPU seconds (slowest rank; includes MPI's busy waiting): less sensitive to other jobs on the machine
            "step_cpu_ms": cpu[0] * 1e3, "ppe_floor_cpu_ms": cpu[1] * 1e3, "ratio_to_floor_cpu": cpu[0] / cpu[1],
            "ppe_floor_zero_guess_us_per_particle": zero_s / n * 1e6, "ppe_floor_zero_guess_ms": zero_s * 1e3,
            "ppe_floor_zero_guess_cpu_ms": cpu[2] * 1e3, "ratio_to_zero_guess_floor": step_s / zero_s,
            "ppe_iterations_mean": float(np.mean(its)), "floor_iterations_mean": floor_its,
            "ppe_method": sim.ppe.method.name,
            # the last timed step's dt (s): the cost per simulated second is step_ms / dt_s
            "dt_s": float(sim.diag["dt"]),
            "floor_zero_guess_iterations_mean": zero_its,
            # wall s from the process launch to the end of the first step, and its parts (rank 0's clock)
            "startup_s": None if launched_at is None else t_first - launched_at,
            "startup_parts_s": {"launch_to_imports": None if launched_at is None else t_enter - launched_at,
                                "imports": t_import - t_enter, "scene_and_set_up": t_built - t_import,
                                "first_step": t_first - t_built},
            "stage_ms": {k: float(v / steps * 1e3) for k, v in zip(names, worst) if v > 0},
            # the same in CPU time of the thread (slowest rank): comparable under load
            "stage_cpu_ms": {k: float(v / steps * 1e3) for k, v in zip(names, worst_cpu) if v > 0},
            "bytes_per_particle": float(mem[0] / n), "rss_total_bytes_per_particle": float(mem[1] / n),
            "memory_peak_window": peak_window}


def worker(spec):
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    rec = measure_case(comm, spec["case"], spec["scene"], spec["overrides"], spec["drop"], spec["steps"],
                       spec.get("warmup", WARMUP), spec.get("floor_reps", 3), spec.get("launched_at"))
    rec["overrides"] = spec["overrides"]
    if comm.Get_rank() == 0:
        Path(spec["out"]).write_text(json.dumps(rec))
    return 0


# ---------------------------------------------------------------------- driver
def run_case(case, ranks, steps, floor_reps, timeout=1800, extra=None, out_dir=OUT):
    """One case as its own mpirun job; returns its record. ``extra``: scene
    overrides on top of the case's own (``--set``)."""
    scene, overrides, drop, _ = CASES[case]
    overrides = dict(overrides, **(extra or {}))
    out = Path(out_dir) / f"{case}_np{ranks}.json"
    out.unlink(missing_ok=True)
    # a child mpirun must not believe it runs inside this process's MPI job
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_", "PMIX_", "PRTE_"))}
    env.update(MPI_ENV)
    # the worker measures its start-up from this moment (same host, same wall clock)
    spec = {"case": case, "scene": scene, "overrides": overrides, "drop": list(drop), "steps": steps,
            "floor_reps": floor_reps, "out": str(out), "launched_at": time.time()}
    cmd = [sys.executable, "-m", "mpi4py", "-m", "mpsmpi.harness.bench", "--worker", json.dumps(spec)]
    if ranks > 1:
        cmd = ["mpirun", "-n", str(ranks), "--oversubscribe"] + cmd
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    if r.returncode or not out.exists():
        tail = "\n".join((r.stderr or r.stdout).strip().splitlines()[-8:])
        raise RuntimeError(f"bench case {case} on {ranks} rank(s) failed (exit {r.returncode}):\n{tail}")
    return json.loads(out.read_text())


def median_records(cases):
    """One case record per (case, ranks): with ``--repeat`` the run of median
    step time (the lower middle of an even count), carrying every run's step
    time in ``step_ms_repeats``; a single run as it is."""
    groups = {}
    for r in cases:
        groups.setdefault((r["case"], r["ranks"]), []).append(r)
    out = []
    for runs in groups.values():
        if len(runs) == 1:
            out.append(runs[0])
            continue
        ranked = sorted(runs, key=lambda r: r["step_ms"])
        out.append(dict(ranked[(len(ranked) - 1) // 2], step_ms_repeats=[r["step_ms"] for r in runs]))
    return out


def _paired_speedups(cases, case, ranks):
    """Speedups 1 -> ``ranks`` of each repeat (the runs of one repeat were taken back to back)."""
    runs = {}
    for r in cases:
        if r["case"] == case and r["ranks"] in (1, ranks):
            runs.setdefault(r.get("repeat", 0), {})[r["ranks"]] = r
    pairs = [p for _, p in sorted(runs.items()) if 1 in p and ranks in p]
    return ([p[1]["step_ms"] / p[ranks]["step_ms"] for p in pairs],
            [p[1]["ppe_floor_ms"] / p[ranks]["ppe_floor_ms"] for p in pairs])


def summarise(cases, np_):
    """Scaling, growth, overhead and target records from the case records
    (with ``--repeat``: the median runs, and the median of the paired speedups)."""
    all_runs, cases = cases, median_records(cases)
    by = {(r["case"], r["ranks"]): r for r in cases}
    out = []
    for (case, ranks), r in sorted(by.items()):
        one = by.get((case, 1))
        if ranks > 1 and one:
            sps, fsps = _paired_speedups(all_runs, case, ranks)
            sp, fsp = float(np.median(sps)), float(np.median(fsps))
            rec = {"record": "scaling", "case": case, "particles": r["particles"], "ranks": [1, ranks],
                   "speedup": sp, "efficiency": sp / ranks, "floor_speedup": fsp, "floor_efficiency": fsp / ranks}
            if len(sps) > 1:
                rec["efficiency_repeats"] = [x / ranks for x in sps]
            out.append(rec)
    dams = sorted({r["case"] for r in cases if r["case"] in CASES and CASES[r["case"]][3] in GROWTH_GROUPS},
                  key=lambda c: by.get((c, 1), by.get((c, np_)))["particles"])
    if len(dams) >= 2:
        for ranks in sorted({1, np_}):
            lo, hi = by.get((dams[0], ranks)), by.get((dams[-1], ranks))
            if lo and hi:
                out.append({"record": "growth", "ranks": ranks, "from": dams[0], "to": dams[-1],
                            "particles": [lo["particles"], hi["particles"]],
                            "ratio": hi["us_per_particle_step"] / lo["us_per_particle_step"],
                            "curve": [[by[(c, ranks)]["particles"], by[(c, ranks)]["us_per_particle_step"]]
                                      for c in dams if (c, ranks) in by]})
    pairs = [(case, base, TARGETS["overhead"]) for case, base in BASELINE.items()]
    for case, base, target in pairs + [(case, base, None) for case, base in REPORTED_OVERHEAD]:
        for ranks in sorted({1, np_}):
            a, b = by.get((case, ranks)), by.get((base, ranks))
            if a and b:
                rec = {"record": "overhead", "case": case, "baseline": base, "ranks": ranks,
                       "added_cost": a["step_ms"] / b["step_ms"] - 1.0, "target": target}
                if a.get("step_cpu_ms") and b.get("step_cpu_ms"):
                    # the same in CPU time of the slowest rank: less disturbed by other jobs on the machine
                    rec["added_cost_cpu"] = a["step_cpu_ms"] / b["step_cpu_ms"] - 1.0
                out.append(rec)
    targets = []
    main = by.get(("dam_break_1e5", np_))
    if main:
        targets.append(("step / PPE floor, dam_break_1e5, np %d" % np_, main["ratio_to_floor"],
                        "<=", TARGETS["ratio_to_floor"]))
    for s in out:
        if s["record"] == "scaling" and s["case"] == "dam_break_1e5":
            targets.append((f"efficiency 1 -> {np_} ranks, dam_break_1e5", s["efficiency"], ">=",
                            TARGETS["efficiency"]))
        if s["record"] == "growth":
            targets.append((f"per-particle-step growth {s['from']} -> {s['to']}, np {s['ranks']}", s["ratio"],
                            "<=", TARGETS["growth"]))
        if s["record"] == "overhead" and s["target"] is not None:
            targets.append((f"added cost {s['case']} vs {s['baseline']}, np {s['ranks']}", s["added_cost"],
                            "<=", TARGETS["overhead"]))
    targets = [t + (6,) for t in targets] + [t + (27,) for t in _targets_27(cases, by, dams)]
    out.append({"record": "targets", "targets": [
        {"what": w, "measured": v, "target": f"{op} {t}", "met": bool(v <= t if op == "<=" else v >= t),
         "issue": issue}
        for w, v, op, t, issue in targets]})
    return out


def _targets_27(cases, by, dams):
    """Issue 27's targets as (what, measured, op, target) from the (median) case records."""
    t27 = TARGETS_27
    out = []
    for r in sorted(cases, key=lambda r: (r["particles"], r["ranks"])):
        small = r["particles"] < SMALL_N
        out.append((f"step / PPE floor ({'1e3-1e4' if small else '1e5-1e6'}), {r['case']}, np {r['ranks']}",
                    r["ratio_to_floor"], "<=", t27["ratio_small" if small else "ratio_large"]))
    for r in cases:
        if r["case"] == "dam_break_1e5" and r["ranks"] == 1 and "ppe_floor_zero_guess_ms" in r:
            out.append(("step / zero-guess PPE floor (issue 6's), dam_break_1e5, np 1",
                        r["step_ms"] / r["ppe_floor_zero_guess_ms"], "<=", t27["step_vs_zero_guess_floor"]))
    if len(dams) >= 2:
        for ranks in sorted({r["ranks"] for r in cases}):
            lo, hi = by.get((dams[0], ranks)), by.get((dams[-1], ranks))
            if lo and hi and lo is not hi:
                out.append((f"growth of step / floor {dams[0]} -> {dams[-1]}, np {ranks}",
                            hi["ratio_to_floor"] / lo["ratio_to_floor"], "<=", t27["ratio_growth"]))
    for r in sorted(cases, key=lambda r: (r["particles"], r["ranks"])):
        if r["particles"] < STARTUP_N and r.get("startup_s") is not None:
            out.append((f"start-up (launch to first step done), {r['case']}, np {r['ranks']}", r["startup_s"], "<=",
                        t27["startup_s"]))
    return out


def _num(v, width, digits):
    """``v`` in a column of ``width`` with ``digits`` decimals, or "-" (a record of an older run lacks it)."""
    return f"{'-':>{width}s}" if v is None else f"{v:{width}.{digits}f}"


def format_table(records):
    cases = [r for r in records if r["record"] == "case"]
    stages = sorted({s for r in cases for s in r["stage_ms"]},
                    key=lambda s: -max(r["stage_ms"].get(s, 0) / r["step_ms"] for r in cases))
    head = (f"{'case':22s} {'N':>8s} {'np':>3s} {'us/(p*st)':>9s} {'floor':>6s} {'ratio':>5s} {'floor0':>6s} "
            f"{'ratio0':>6s} {'its':>4s} {'fits':>4s} {'f0its':>5s} {'start':>5s} {'B/p':>6s}  "
            + " ".join(f"{s[:9]:>9s}" for s in stages))
    lines = [head, "-" * len(head)]
    for r in median_records(cases):
        lines.append(f"{r['case']:22s} {r['particles']:8d} {r['ranks']:3d} {r['us_per_particle_step']:9.2f} "
                     f"{r['ppe_floor_us_per_particle']:6.2f} {r['ratio_to_floor']:5.2f} "
                     f"{_num(r.get('ppe_floor_zero_guess_us_per_particle'), 6, 2)} "
                     f"{_num(r.get('ratio_to_zero_guess_floor'), 6, 2)} {r['ppe_iterations_mean']:4.1f} "
                     f"{_num(r.get('floor_iterations_mean'), 4, 1)} {_num(r.get('floor_zero_guess_iterations_mean'), 5, 1)} "
                     f"{_num(r.get('startup_s'), 5, 2)} {r['bytes_per_particle']:6.0f}  " +
                     " ".join(f"{r['stage_ms'].get(s, 0):9.1f}" for s in stages))
    lines.append("(us/(p*st), floor: microseconds per particle and step; ratio = step / PPE floor (as the step "
                 "solves: its defaults and initial guess, set up afresh); floor0, ratio0: the same for issue 6's floor "
                 "(zero guess); its, fits, f0its: CG iterations of the steps and the two floors; start: s from the "
                 "launch to the end of the first step; B/p: bytes per particle; stage columns: mean ms per step, "
                 "slowest rank)")
    for r in records:
        if r["record"] == "scaling":
            reps = r.get("efficiency_repeats")
            each = f"; the {len(reps)} repeats " + " / ".join(f"{100 * e:.0f}" for e in reps) + " %" if reps else ""
            lines.append(f"scaling {r['case']}: speedup {r['speedup']:.2f} on {r['ranks'][1]} ranks, efficiency "
                         f"{100 * r['efficiency']:.0f} % (PPE floor {100 * r['floor_efficiency']:.0f} %){each}")
        elif r["record"] == "growth":
            lines.append(f"growth np {r['ranks']}: {r['from']} -> {r['to']}: x{r['ratio']:.2f} per particle-step")
        elif r["record"] == "overhead":
            cpu = f" (CPU {100 * r['added_cost_cpu']:+.0f} %)" if r.get("added_cost_cpu") is not None else ""
            lines.append(f"overhead np {r['ranks']}: {r['case']} vs {r['baseline']}: "
                         f"{100 * r['added_cost']:+.0f} %{cpu}" + ("" if r.get("target") is not None else
                                                                   " (reported, no target)"))
        elif r["record"] == "targets":
            for t in r["targets"]:
                lines.append(f"target {'met    ' if t['met'] else 'MISSED '} {t['what']}: {t['measured']:.3f} "
                             f"(target {t['target']}; issue {t.get('issue', 6)})")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m mpsmpi.harness.bench", description=__doc__.splitlines()[0])
    p.add_argument("--np", type=int, default=2, help="ranks of the parallel runs (default 2)")
    p.add_argument("--steps", type=int, default=20, help="timed steps of the <= 1e5 cases (default 20)")
    p.add_argument("--big", action="store_true", help="also the ~1e6-particle dam break (a few minutes)")
    p.add_argument("--big-steps", type=int, default=3, help="timed steps of the 1e6 case (default 3)")
    p.add_argument("--surface-steps", type=int, default=30,
                   help="timed steps of the surface-tension cases (default 30: with 10, their added cost "
                        "read -20 to +63 %% in runs where 30 steps read +13 to +25 %%)")
    p.add_argument("--steps-3d", type=int, default=10, help="timed steps of the 3D case (default 10)")
    p.add_argument("--small-steps", type=int, default=100,
                   help="timed steps of the small CSF drops, 1e3 and 5e3 particles (default 100)")
    p.add_argument("--no-small", action="store_true", help="skip the small CSF drops")
    p.add_argument("--no-3d", action="store_true", help="skip the 3D case")
    p.add_argument("--no-surface", action="store_true", help="skip the surface-tension cases")
    p.add_argument("--cases", nargs="+", choices=sorted(CASES), help="only these cases")
    p.add_argument("--floor-reps", type=int, default=3, help="repetitions of the PPE floor solve (median)")
    p.add_argument("--out", default=str(OUT), help=f"folder of summary.json and the case records (default {OUT})")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key in every case (TOML value), e.g. "
                        "--set pressure.preconditioner_reuse_steps=10")
    p.add_argument("--repeat", type=int, default=1,
                   help="runs of each case, the 1- and NP-rank runs interleaved (1, NP, 1, NP, ...); the table "
                        "and the targets read each case's median run and the median of the paired speedups "
                        "(default 1)")
    p.add_argument("--worker", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        return worker(json.loads(args.worker))
    if args.np < 1:
        p.error("--np must be >= 1")
    if args.repeat < 1:
        p.error("--repeat must be >= 1")
    from ..cli import parse_overrides

    try:
        extra = parse_overrides(args.set)
    except ValueError as e:
        p.error(str(e))
    names = args.cases or [c for c, v in CASES.items()
                           if v[3] == "size" or (v[3] == "big" and args.big) or (v[3] == "small" and not args.no_small)
                           or (v[3] == "3d" and not args.no_3d) or (v[3] == "surface" and not args.no_surface)]
    from ..scene import SceneError

    for case in names:   # a bad --set fails here, before any run, as "file: key: reason"
        scene, overrides, drop, _ = CASES[case]
        try:
            build_scene(scene, dict(overrides, **extra), drop)
        except SceneError as e:
            print(f"bench: {e}", file=sys.stderr)
            return 2
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    load0 = os.getloadavg()
    t_start = time.time()
    records = []
    for case in names:
        group = CASES[case][3]
        steps = {"big": args.big_steps, "surface": args.surface_steps, "3d": args.steps_3d,
                 "small": args.small_steps}.get(group, args.steps)
        # surface-tension overheads are measured on NP ranks only (the 1e5 cases of interest)
        for rep in range(args.repeat):
            for ranks in ([args.np] if group == "surface" else sorted({1, args.np})):
                again = f" (repeat {rep + 1} of {args.repeat})" if args.repeat > 1 else ""
                print(f"bench: {case} on {ranks} rank(s), {steps} steps{again} ...", flush=True)
                t0 = time.time()
                rec = run_case(case, ranks, steps, 1 if group == "big" else args.floor_reps, extra=extra,
                               out_dir=out_dir)
                records.append(dict(rec, repeat=rep))
                print(f"bench:   {time.time() - t0:.0f} s", flush=True)
    records += summarise(records, args.np)
    records.append({"record": "meta", "command": "python -m mpsmpi.harness.bench " + " ".join(argv or sys.argv[1:]),
                    "date": time.strftime("%Y-%m-%d %H:%M"), "wall_s": time.time() - t_start,
                    "loadavg_before": load0, "loadavg_after": os.getloadavg(), "cpus": os.cpu_count()})
    (out_dir / "summary.json").write_text(json.dumps(records, indent=1))
    print(format_table(records))
    print(f"load average before {load0[0]:.2f}, after {os.getloadavg()[0]:.2f} ({os.cpu_count()} CPUs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
