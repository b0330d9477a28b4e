"""What the domain decomposition sends, rank by rank: owned, halo, neighbour ranks, bytes, migrations.

    mpirun -n 4 --oversubscribe .venv/bin/python -m mpi4py tools/halo_census.py jobs/dam_break.toml --set l0=0.002
    mpirun -n 16 --oversubscribe .venv/bin/python -m mpi4py tools/halo_census.py jobs/3d/dam_break.toml --steps 2
    mpirun -n 8 --oversubscribe .venv/bin/python -m mpi4py tools/halo_census.py jobs/3d/dam_break.toml \
        --set parallel.decomposition=bisection        # boxes instead of slabs
    .venv/bin/python tools/halo_census.py --summarize /tmp/census/*.json     # one line per --json record

Runs ``--steps`` steps of the scene and prints, per rank and per step (the
mean over the steps): the owned particles, the thickness in l0 of its slab
or box (its shortest cut side, within the particles' extent; ``sides_l0``
and ``faces`` in the record give every side and how many of its two faces
border another rank), the
halo copies received and sent, the ranks it exchanges halo rows with, the
halo bytes sent (every exchange of a step that goes through
``mpsmpi.parallel.exchange``: the halo's whole-particle gather, every field
refresh, the Alltoall of the row counts), the particles that migrated in and
out, and the PPE's ghost columns (the off-rank unknowns one matrix-vector
product of CG fetches, from the last step's matrix) with the ranks that own
them. Counts, not times: an oversubscribed run gives the same counts as a
real one (docs/performance.md, "Domain decomposition and scaling").

The bytes are read from ``exchange.TRAFFIC``, the tally every exchange
keeps, not recomputed here; the halo rows are the step's own ``HaloPlan``.
Not counted: the reducer's scalar all-reduces (a few per step, 8-64 bytes
each) and PETSc/hypre's own messages beyond the fine-level mat-vec (CG's two
dot products per iteration; BoomerAMG's coarse levels).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

HALO_PURPOSES = ("halo_gather", "halo_update", "halo_counts")


def _ppe_ghosts(sim, reducer):
    """(off-rank columns of this rank's PPE rows, ranks owning them) of the last solve (collective)."""
    indptr, indices = sim.ppe.last_system[:2]
    n_loc = len(indptr) - 1
    rstart = reducer.offset(n_loc)
    starts = np.asarray(reducer.gather(rstart), np.int64)
    cols = np.unique(indices[(indices < rstart) | (indices >= rstart + n_loc)])
    owners = np.unique(np.searchsorted(starts, cols, side="right") - 1)
    return len(cols), len(owners)


def census(sim, steps):
    """One dict per rank (on every rank) of the per-step means over ``steps`` steps of ``sim`` (collective)."""
    from mpsmpi.parallel.exchange import TRAFFIC

    states = []
    step_state = sim._step_state

    def keep(dt, *args, **kw):
        st = step_state(dt, *args, **kw)
        states.append(st)
        return st

    sim._step_state = keep           # the step's own StepState (its HaloPlan), as it is built
    sim.ppe.keep_system = True
    red = sim.reducer
    acc = {}
    try:
        for _ in range(steps):
            TRAFFIC.reset()
            sim.step()
            st = states.pop()
            plan = st.plan
            peers = (plan.send_counts > 0) | (getattr(plan, "recv_counts", plan.send_counts) > 0)
            row = {
                "owned": st.n_own,
                "halo_received": plan.n_recv,
                "halo_in_state": len(st.pos) - st.n_own,
                "halo_sent": len(plan.send_index),
                "neighbour_ranks": int(peers.sum()),
                "halo_messages": sum(TRAFFIC.calls.get(k, 0) for k in HALO_PURPOSES),
                "halo_bytes_sent": sum(TRAFFIC.bytes_sent.get(k, 0) for k in HALO_PURPOSES),
                "halo_bytes_received": sum(TRAFFIC.bytes_received.get(k, 0) for k in HALO_PURPOSES),
                "gather_rows_received": int(TRAFFIC.received.get("halo_gather", np.zeros(1)).sum()),
                "migrated_out": int(TRAFFIC.sent.get("migrate", np.zeros(1)).sum()),
                "migrated_in": int(TRAFFIC.received.get("migrate", np.zeros(1)).sum()),
                "migrate_bytes_sent": TRAFFIC.bytes_sent.get("migrate", 0) + TRAFFIC.bytes_sent.get("migrate_counts", 0),
                "halo_refreshes": TRAFFIC.calls.get("halo_update", 0),
                "cg_iterations": sim.ppe.ksp.getIterationNumber(),
            }
            for k, v in row.items():
                acc[k] = acc.get(k, 0) + v
        ghosts, ghost_ranks = _ppe_ghosts(sim, red)
    finally:
        sim._step_state = step_state
    mine = {k: v / steps for k, v in acc.items()}
    sides, faces = _box_within_extent(sim, red)
    cut = [a for a in range(len(sides)) if faces[a]] or [0]
    mine.update(rank=sim.rank, layout=sim.decomposition.name, thickness_l0=min(sides[a] for a in cut),
                sides_l0=sides, faces=faces, ppe_ghost_columns=ghosts, ppe_ghost_ranks=ghost_ranks,
                ppe_bytes_per_matvec=ghosts * 8)
    return red.gather(mine)


def _box_within_extent(sim, red):
    """(sides l0, faces) of this rank's slab or box cut to the particles' extent (collective):
    the side along each axis, and how many of its two faces lie inside the extent (border a rank)."""
    lo, hi = sim.decomposition.boxes()
    lo, hi = lo[sim.rank], hi[sim.rank]
    pos = sim.parts.pos[:, :len(lo)]
    ext = red.max_into(np.concatenate([-pos.min(axis=0, initial=np.inf), pos.max(axis=0, initial=-np.inf)]))
    e_lo, e_hi = -ext[:len(lo)], ext[len(lo):]
    sides = [(min(h, b) - max(a, l)) / sim.scene.l0 for a, b, l, h in zip(lo, hi, e_lo, e_hi)]
    faces = [int(l < a < h) + int(l < b < h) for a, b, l, h in zip(lo, hi, e_lo, e_hi)]
    return sides, faces


COLUMNS = [("rank", "rank", "d"), ("owned", "owned", ".0f"), ("thickness_l0", "thin/l0", ".1f"),
           ("halo_received", "halo in", ".0f"), ("halo_sent", "halo out", ".0f"),
           ("neighbour_ranks", "nbr", ".0f"), ("halo_messages", "msgs", ".0f"),
           ("halo_bytes_sent", "kB out/step", "k"), ("migrated_out", "migr out", ".1f"),
           ("migrated_in", "migr in", ".1f"), ("ppe_ghost_columns", "PPE ghosts", "d"),
           ("ppe_ghost_ranks", "PPE nbr", "d")]


def format_table(rows):
    """The census as a Markdown table, one line per rank, then the totals."""
    head = "| " + " | ".join(h for _, h, _ in COLUMNS) + " |"
    lines = [head, "|" + "---|" * len(COLUMNS)]

    def cell(v, f):
        return f"{v / 1e3:.1f}" if f == "k" else format(v, f)

    for r in rows:
        lines.append("| " + " | ".join(cell(r[k], f) for k, _, f in COLUMNS) + " |")
    return "\n".join(lines)


def summary(rows, r_list_l0):
    """Totals over the ranks: halo / owned, the largest neighbour count, bytes per step."""
    owned = sum(r["owned"] for r in rows)
    halo = sum(r["halo_received"] for r in rows)
    return {"ranks": len(rows), "layout": rows[0].get("layout", "slabs"), "particles": owned,
            "halo_width_l0": r_list_l0,
            "halo_over_owned": halo / owned, "max_halo_over_owned": max(r["halo_received"] / r["owned"] for r in rows),
            "min_thickness_l0": min(r["thickness_l0"] for r in rows),
            "max_neighbour_ranks": max(r["neighbour_ranks"] for r in rows),
            "halo_bytes_per_step": sum(r["halo_bytes_sent"] for r in rows),
            "halo_bytes_per_particle_step": sum(r["halo_bytes_sent"] for r in rows) / owned,
            "ppe_ghosts_over_owned": sum(r["ppe_ghost_columns"] for r in rows) / owned,
            "migrated_per_step": sum(r["migrated_out"] for r in rows)}


def summary_table(paths):
    """One Markdown line per census record (``--json`` files): the totals of ``summary``."""
    lines = ["| scene | set | layout | particles | ranks | thinnest slab or box / w | halo/owned (worst rank) | "
             "max nbr | halo kB/step | B/particle-step | PPE ghosts/owned | migrated/step |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for path in paths:
        rec = json.loads(Path(path).read_text())
        s, l0 = rec["summary"], " ".join(rec["set"])
        lines.append(f"| {rec['scene']} | {l0} | {s.get('layout', 'slabs')} | {s['particles']:.0f} | {s['ranks']} | "
                     f"{s['min_thickness_l0'] / s['halo_width_l0']:.2f} | {s['halo_over_owned']:.3f} "
                     f"({s['max_halo_over_owned']:.2f}) | {s['max_neighbour_ranks']:.0f} | "
                     f"{s['halo_bytes_per_step'] / 1e3:.0f} | {s['halo_bytes_per_particle_step']:.1f} | "
                     f"{s['ppe_ghosts_over_owned']:.3f} | {s['migrated_per_step']:.1f} |")
    return "\n".join(lines)


def main(argv=None):
    if argv is None:
        argv = sys.argv[1:]
    if argv and argv[0] == "--summarize":
        print(summary_table(argv[1:]))
        return 0
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                epilog="--summarize FILE.json ...: one line per earlier --json record instead")
    p.add_argument("scene")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--steps", type=int, default=3)
    p.add_argument("--warmup", type=int, default=0, help="steps run first, not counted (a flow that moves migrates)")
    p.add_argument("--json", metavar="FILE", help="also write the rows and the summary here (rank 0)")
    args = p.parse_args(argv)

    from mpi4py import MPI

    from mpsmpi.cli import parse_overrides
    from mpsmpi.harness.bench import build_scene
    from mpsmpi.stepper import Simulation

    sim = Simulation(build_scene(args.scene, parse_overrides(args.set)), MPI.COMM_WORLD)
    try:
        for _ in range(args.warmup):
            sim.step()
        rows = census(sim, args.steps)
    finally:
        sim.ppe.destroy()
    if sim.rank > 0:
        return 0
    s = summary(rows, sim.r_halo / sim.scene.l0)
    print(f"{args.scene} {' '.join(args.set)}: {s['particles']} particles, {s['ranks']} ranks, "
          f"halo width r_halo = {s['halo_width_l0']:.2f} l0, {args.steps} steps after {args.warmup} "
          f"(per-step means, t = {sim.t:.4g} s)")
    print(format_table(rows))
    print(f"{s['layout']}: halo/owned {s['halo_over_owned']:.3f} (worst rank {s['max_halo_over_owned']:.3f}); thinnest "
          f"{s['min_thickness_l0']:.1f} l0; halo {s['halo_bytes_per_step'] / 1e3:.1f} kB/step = "
          f"{s['halo_bytes_per_particle_step']:.1f} B/particle-step; PPE ghosts/owned {s['ppe_ghosts_over_owned']:.3f}; "
          f"migrated {s['migrated_per_step']:.1f}/step")
    if args.json:
        Path(args.json).write_text(json.dumps({"scene": args.scene, "set": args.set, "steps": args.steps,
                                               "warmup": args.warmup, "t": sim.t,
                                               "summary": s, "ranks": rows}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
