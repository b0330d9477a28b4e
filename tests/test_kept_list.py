"""``[kernel] keep_skin``: the neighbour list kept over steps (a Verlet list).

Between builds the kept list must hold, at the current positions, every pair the
step's kernels read: all within r + skin (the one-step list's reach) of every
owned particle; and the run must stay the run without it but for the order of
the sums (round-off). 1 vs 2 ranks: tests/test_parallel.py.
"""
import numpy as np
import pytest
from mpi4py import MPI

from mpsmpi.kernels.neighbours import build_neighbour_list
from mpsmpi.scene import load_scene
from mpsmpi.stepper import Simulation


def _run(over, steps, check=None):
    sim = Simulation(load_scene("jobs/droplet_oscillation.toml", over), MPI.COMM_SELF)
    try:
        for _ in range(steps):
            sim.step()
            if check is not None:
                check(sim)
    finally:
        sim.ppe.destroy()
    return sim


def test_the_kept_list_holds_every_pair_within_the_one_step_reach_and_is_rebuilt_when_due():
    keep = 0.3
    seen = []

    def check(sim):
        lists = sim._kept.lists
        pos = sim.parts.pos
        reach = sim.r_list - sim.keep_skin
        # the one-step list at the positions the next step starts from (its r^n)
        ptr, idx = build_neighbour_list(pos, sim.parts.gid, sim.parts.n, reach)
        moved = np.sqrt(((pos - sim._kept.pos) ** 2).sum(axis=1)).max()
        seen.append(moved)
        if moved > 0.5 * sim.keep_skin:
            return               # the next step builds anew
        for i in range(0, sim.parts.n, 7):
            assert set(idx[ptr[i]:ptr[i + 1]]) <= set(lists[1][lists[0][i]:lists[0][i + 1]])

    sim = _run({"kernel.keep_skin": keep}, 40, check)
    base = _run({}, 0)
    assert sim.r_list == pytest.approx(base.r_list + keep * sim.scene.l0)
    assert sim.r_halo == pytest.approx(base.r_halo + keep * sim.scene.l0)
    # kept over steps, and rebuilt: the drop's particles move more than keep/2 in these 40 steps
    assert 1 < sim.list_builds < 40
    assert max(seen) > 0.5 * sim.keep_skin


def test_the_kept_list_moves_the_run_by_round_off_only_and_off_is_a_list_every_step():
    steps = 30
    off = _run({}, steps)
    zero = _run({"kernel.keep_skin": 0.0}, steps)
    kept = _run({"kernel.keep_skin": 0.3}, steps)
    assert off.list_builds == zero.list_builds == steps
    assert np.array_equal(off.parts.pos, zero.parts.pos)
    assert kept.list_builds < steps
    o, k = np.argsort(off.parts.gid), np.argsort(kept.parts.gid)
    l0 = off.scene.l0
    assert np.abs(off.parts.pos[o] - kept.parts.pos[k]).max() < 1e-6 * l0
    p = np.abs(off.parts.pressure).max()
    assert np.abs(off.parts.pressure[o] - kept.parts.pressure[k]).max() < 1e-5 * p
