"""Step a scene on one rank and record what its free surface does, step by step.

    python tools/water_probe.py jobs/water_drop.toml --set KEY=VALUE ... --out /tmp/probe.npz

Per step (sorted by particle id, so steps compare): the surface flags' flips
(entered / left the PPE's Dirichlet set), the smallest distance from a surface
particle to any other particle (and the pair), the largest speed of a surface
particle and of any particle, the PPE iterations, and the stepper's own
diagnostics. Every ``--frame-every`` s the positions and velocities (for the
energy rule and the drop's area offline), and a ring of the last ``--ring``
steps' full state (positions, velocities, pressures, flags, PND) that is
written whatever ends the run: a divergence (its message kept) or t_end.
Why a tool and not the run file: the run file holds frames every 0.5 ms, while
what throws a particle out happens within a few steps (docs/journal/convergence.md 12).
"""
from __future__ import annotations

import argparse
import collections
import sys
import time

import numpy as np


def nearest(pos, rows):
    """(distance, partner) of the nearest other particle of each row in ``rows`` (m)."""
    d2 = ((pos[rows, None, :] - pos[None, :, :]) ** 2).sum(axis=2)
    d2[np.arange(len(rows)), rows] = np.inf
    j = d2.argmin(axis=1)
    return np.sqrt(d2[np.arange(len(rows)), j]), j


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--out", required=True)
    ap.add_argument("--ring", type=int, default=400, help="steps of full state kept before the end")
    ap.add_argument("--frame-every", type=float, default=5.0e-4, help="s between stored frames")
    ap.add_argument("--t-end", type=float, default=None)
    a = ap.parse_args(argv)

    from mpi4py import MPI

    from mpsmpi.cli import parse_overrides
    from mpsmpi.kernels import FLUID
    from mpsmpi.scene import load_scene
    from mpsmpi.pressure_poisson import PPESolveError
    from mpsmpi.stepper import DivergenceError, Simulation

    sc = load_scene(a.scene, parse_overrides(a.set))
    sim = Simulation(sc, MPI.COMM_SELF)
    t_end = a.t_end or sc.time.t_end
    captured = {}
    predictor = sim._surface_at_predictor

    def keep_pnd(st):
        predictor(st)
        captured["pnd"] = st.pnd.copy()
        captured["gid"] = st.gid[:st.n_own].copy()

    sim._surface_at_predictor = keep_pnd

    def sorted_state():
        p = sim.parts
        o = np.argsort(p.gid)
        pnd = captured["pnd"][np.argsort(captured["gid"])]   # the predictor's rows are the kept rows
        return p.pos[o], p.vel[o], p.pressure[o], p.surface[o], p.kind[o], pnd

    series = collections.defaultdict(list)
    frames = collections.defaultdict(list)
    ring = collections.deque(maxlen=a.ring)
    prev = None
    next_frame = 0.0
    reason = "t_end"
    wall0 = time.perf_counter()
    n0 = sim.ctx.n0

    def frame(pos, vel):
        frames["t"].append(sim.t)
        frames["pos"].append(pos.astype(np.float32))
        frames["vel"].append(vel.astype(np.float32))

    pos0 = sim.parts.pos[np.argsort(sim.parts.gid)]
    frame(pos0, sim.parts.vel[np.argsort(sim.parts.gid)])
    next_frame += a.frame_every
    try:
        while sim.t < t_end - 1e-12 * t_end:
            sim.step()
            pos, vel, p, surf, kind, pnd = sorted_state()
            fl = kind == FLUID
            rows = np.nonzero(surf & fl)[0]
            dist, partner = nearest(pos, rows) if len(rows) else (np.array([np.inf]), np.array([0]))
            k = int(dist.argmin())
            speed = np.linalg.norm(vel, axis=1)
            series["step"].append(sim.step_no)
            series["t"].append(sim.t)
            series["dt"].append(sim.diag["dt"])
            series["ppe_iterations"].append(sim.diag["ppe_iterations"])
            series["n_surface"].append(len(rows))
            series["entered"].append(int((surf & ~prev).sum()) if prev is not None else 0)
            series["left"].append(int((~surf & prev).sum()) if prev is not None else 0)
            series["min_surface_gap"].append(float(dist[k]) / sc.l0)
            series["min_surface_pair"].append((int(rows[k]), int(partner[k])) if len(rows) else (-1, -1))
            series["max_surface_speed"].append(float(speed[rows].max()) if len(rows) else 0.0)
            series["max_speed"].append(float(speed[fl].max()))
            series["argmax_speed"].append(int(np.nonzero(fl)[0][speed[fl].argmax()]))
            series["min_pnd_surface"].append(float(pnd[rows].min() / n0) if len(rows) else 1.0)
            for key in ("kinetic_energy", "pnd_interior_mean", "n_fluid", "inertia_xx", "inertia_yy",
                        "deformation", "work_pressure", "work_corrections"):
                if key in sim.diag:
                    series[key].append(sim.diag[key])
            ring.append((sim.step_no, sim.t, pos.copy(), vel.copy(), p.copy(), surf.copy(), pnd.copy()))
            prev = surf
            if sim.t >= next_frame - 1e-12:
                frame(pos, vel)
                next_frame += a.frame_every
            if sim.step_no % 1000 == 0:
                print(f"step {sim.step_no} t {sim.t:.5g} wall {time.perf_counter() - wall0:.0f} s "
                      f"gap {series['min_surface_gap'][-1]:.3f} l0 flips {series['entered'][-1]}/"
                      f"{series['left'][-1]}", flush=True)
    except (DivergenceError, PPESolveError) as e:
        reason = str(e)
        print(f"diverged: {reason}", flush=True)
    finally:
        sim.ppe.destroy()
    wall = time.perf_counter() - wall0
    out = {f"s_{k}": np.asarray(v) for k, v in series.items()}
    out.update({f"f_{k}": np.asarray(v) for k, v in frames.items()})
    if ring:
        cols = list(zip(*ring))
        for name, c in zip(("step", "t", "pos", "vel", "pressure", "surface", "pnd"), cols):
            out[f"r_{name}"] = np.asarray(c)
    out["kind"] = sorted_state()[4]
    np.savez_compressed(a.out, reason=reason, wall_s=wall, l0=sc.l0, n0=n0, **out)
    print(f"{reason}; {sim.step_no} steps, t = {sim.t:.6g} s, wall {wall:.0f} s -> {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
