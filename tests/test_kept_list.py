"""``[kernel] keep_skin``: the neighbour list kept over steps (a Verlet list).

Every step takes its lists from the kept one (built within r_list + keep_skin): its
entries within each radius at the step's r^n, in the kept list's order. They must be
exactly the entries a search of that step gives (so every kernel, also those that read
a whole row such as the interface depth's column, reads what it reads without
keep_skin), and the run must stay the run without it but for the order of the sums
(round-off). 1 vs 2 ranks: tests/test_parallel.py; resume: tests/test_checkpoint.py.
"""
import numpy as np
import pytest
from mpi4py import MPI

from mpsmpi.kernels.neighbours import build_neighbour_list, filtered_list
from mpsmpi.scene import load_scene
from mpsmpi.stepper import Simulation


def _rows(ptr, idx, n):
    return [set(idx[ptr[i]:ptr[i + 1]].tolist()) for i in range(n)]


def _run(scene, over, steps, check_lists=False):
    sim = Simulation(load_scene(scene, over), MPI.COMM_SELF)
    if check_lists:
        original = sim._neighbour_list

        def checked(st, build=True):
            original(st, build)
            radii = (sim.r_pnd,) + ((sim.r_lap,) if sim.r_lap < sim.r_list else ())
            want = build_neighbour_list(st.pos, st.gid, st.n_own, sim.r_list, radii)
            got = (st.ptr, st.idx, st.ptr_pnd, st.idx_pnd) + ((st.ptr_lap, st.idx_lap) if len(want) > 4 else ())
            for k in range(0, len(want), 2):
                assert _rows(got[k], got[k + 1], st.n_own) == _rows(want[k], want[k + 1], st.n_own), (sim.step_no, k)

        sim._neighbour_list = checked
    try:
        for _ in range(steps):
            sim.step()
    finally:
        sim.ppe.destroy()
    return sim


def test_a_filtered_list_is_the_search_s_list_in_the_longer_list_s_order():
    rng = np.random.default_rng(3)
    for d in (2, 3):
        pos = rng.uniform(0, 1, (3000 if d == 2 else 4000, d))
        gid = rng.permutation(len(pos))
        long = build_neighbour_list(pos, gid, len(pos), 0.08)
        moved = pos + rng.uniform(-0.01, 0.01, pos.shape) / np.sqrt(d)     # every move < 0.01: within the skin
        got = filtered_list(long[0], long[1], moved, len(pos), 0.06, inner=(0.03, 0.045), fill=(1.0, 0.1, 0.1))
        want = build_neighbour_list(moved, gid, len(pos), 0.06, inner=(0.03, 0.045))
        for k in range(0, 6, 2):
            assert _rows(got[k], got[k + 1], len(pos)) == _rows(want[k], want[k + 1], len(pos)), (d, k)
        # in the longer list's order
        for i in range(0, len(pos), 37):
            row = long[1][long[0][i]:long[0][i + 1]].tolist()
            sub = got[1][got[0][i]:got[0][i + 1]].tolist()
            assert sub == [j for j in row if j in set(sub)]


@pytest.mark.parametrize("scene", ["jobs/droplet_oscillation.toml", "jobs/merging_drops.toml"])
def test_every_step_s_lists_are_its_search_s_and_the_list_is_kept_and_rebuilt(scene):
    sim = _run(scene, {"kernel.keep_skin": 0.3}, 40, check_lists=True)
    base = Simulation(load_scene(scene), MPI.COMM_SELF)
    base.ppe.destroy()
    keep = 0.3 * sim.scene.l0
    assert sim.r_list == base.r_list and sim.r_halo_kept == pytest.approx(base.r_halo + keep)
    assert sim.r_order == pytest.approx(max(base.r_halo, base.r_list + keep))
    # kept over steps, and rebuilt: the drop's particles move more than keep/2 in these 40 steps
    assert 1 < sim.list_builds < 40


@pytest.mark.parametrize("scene", ["jobs/droplet_oscillation.toml", "jobs/merging_drops.toml"])
def test_the_kept_list_moves_the_run_by_round_off_only_and_off_is_a_list_every_step(scene):
    """The merging pair reads its interface depth along each column over a whole row (the
    crevice between the drops): a list that reached further would read other particles."""
    steps = 30
    off = _run(scene, {}, steps)
    zero = _run(scene, {"kernel.keep_skin": 0.0}, steps)
    kept = _run(scene, {"kernel.keep_skin": 0.3}, steps)
    assert off.list_builds == zero.list_builds == steps
    assert np.array_equal(off.parts.pos, zero.parts.pos)
    assert kept.list_builds < steps
    o, k = np.argsort(off.parts.gid), np.argsort(kept.parts.gid)
    l0 = off.scene.l0
    assert np.abs(off.parts.pos[o] - kept.parts.pos[k]).max() < 1e-9 * l0
    p = np.abs(off.parts.pressure).max()
    assert np.abs(off.parts.pressure[o] - kept.parts.pressure[k]).max() < 1e-7 * p
