"""MPI, 3D: 1-vs-2-rank agreement of the 3D scenes (run under mpirun -n 2).

The tolerance argument of tests/test_parallel.py holds unchanged in 3D:
neighbour sums are in global-id order, so only the pressure solve depends on
the partition (BoomerAMG, CG to rtol). We require positions within 1e-6 l0
and pressures within 1e-5 of their maximum.
"""
import numpy as np
import pytest
from mpi4py import MPI

from mpsmpi.scene import load_scene
from mpsmpi.stepper import Simulation

comm = MPI.COMM_WORLD


def _final_state(sim):
    p = sim.parts
    g = sim.comm.allgather((p.gid, p.pos, p.pressure))
    gid = np.concatenate([a[0] for a in g])
    order = np.argsort(gid)
    return gid[order], np.concatenate([a[1] for a in g])[order], np.concatenate([a[2] for a in g])[order]


def _compare(scene, steps):
    par = Simulation(scene, comm)
    ser = Simulation(scene, MPI.COMM_SELF)
    try:
        for _ in range(steps):
            par.step()
            ser.step()
        g2, x2, p2 = _final_state(par)
        g1, x1, p1 = _final_state(ser)
    finally:
        par.ppe.destroy()
        ser.ppe.destroy()
    assert x1.shape[1] == 3
    assert np.array_equal(g1, g2)
    dx = np.abs(x1 - x2).max() / scene.l0
    dp = np.abs(p1 - p2).max() / max(np.abs(p1).max(), 1e-300)
    if comm.rank == 0:
        print(f"{scene.name}: {steps} steps, 1 vs {comm.size} ranks: max |dx|/l0 = {dx:.2e}, max |dP|/Pmax = {dp:.2e}")
    assert dx < 1e-6 and dp < 1e-5
    return par, ser


@pytest.mark.mpi(min_size=2)
def test_3d_hydrostatic_agrees_between_1_and_2_ranks():
    sc = load_scene("jobs/3d/hydrostatic.toml", {"l0": 0.01, "parallel.rebalance_every": 7})
    par, _ = _compare(sc, 15)
    # both ranks own particles: the slab split is real
    assert min(comm.allgather(par.parts.n)) > 0


@pytest.mark.mpi(min_size=2)
def test_3d_dam_break_agrees_between_1_and_2_ranks():
    sc = load_scene("jobs/3d/dam_break.toml", {"l0": 0.0125, "parallel.rebalance_every": 10})
    par, ser = _compare(sc, 40)
    assert par.diag["max_speed"] > 0.1 and par.diag["x_max"] == pytest.approx(ser.diag["x_max"], rel=1e-9)


@pytest.mark.mpi(min_size=2)
def test_3d_csf_drop_agrees_between_1_and_2_ranks():
    # R/l0 = 6 sphere (~900 particles), mode-2 start: curvature fit, smoothing and halo kappa in 3D
    sc = load_scene("jobs/3d/droplet_oscillation.toml", {"l0": 1.0e-3 / 6})
    par, ser = _compare(sc, 8)
    assert par.diag["surface_energy"] == pytest.approx(ser.diag["surface_energy"], rel=1e-6)
