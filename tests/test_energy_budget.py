"""Per-stage kinetic-energy observables (``work_explicit``, ``work_pressure``,
``work_corrections``; mpsmpi/stepper.py): they add up to each step's change of
``kinetic_energy``, the energy-guarded velocity filter's share is never
positive, and 1 and 2 ranks record the same budget (MPI)."""
import numpy as np
import pytest
from mpi4py import MPI

from mpsmpi.scene import load_scene
from mpsmpi.stepper import Simulation
from tests.helpers import compare_rank_counts

WORK = ("work_explicit", "work_pressure", "work_corrections")


def _scene():
    # viscosity (explicit), the CSF Laplace pressure (pressure stage) and the guarded filter (corrections)
    return load_scene("jobs/droplet_oscillation.toml", {"l0": 1e-4, "velocity_filter.fraction": 0.3})


def _kinetic(sim):
    fluid = sim.parts.kind == 0
    m = sim.scene.material.density * sim.scene.l0 ** sim.scene.dim
    return 0.5 * m * float((sim.parts.vel[fluid] ** 2).sum())


def test_the_stage_works_add_up_to_the_change_of_kinetic_energy():
    sim = Simulation(_scene(), MPI.COMM_SELF)
    try:
        ke = _kinetic(sim)
        seen = dict.fromkeys(WORK, 0.0)
        for _ in range(25):
            sim.step()
            d = sim.diag
            assert d["kinetic_energy"] == pytest.approx(_kinetic(sim), rel=1e-12)
            budget = sum(d[k] for k in WORK)
            assert budget == pytest.approx(d["kinetic_energy"] - ke, rel=1e-9, abs=1e-12 * d["kinetic_energy"])
            # the guard: the filter's step removes kinetic energy or leaves it (round-off aside)
            assert d["work_corrections"] <= 1e-12 * d["kinetic_energy"]
            for k in WORK:
                seen[k] = max(seen[k], abs(d[k]))
            ke = d["kinetic_energy"]
    finally:
        sim.ppe.destroy()
    # each stage does work in this scene: the test would not see a stage that records nothing
    assert all(v > 0.0 for v in seen.values()), seen


@pytest.mark.mpi(min_size=2)
def test_the_energy_budget_agrees_between_1_and_2_ranks():
    par, ser = compare_rank_counts(_scene(), 20)
    scale = ser.diag["kinetic_energy"]
    for k in WORK:
        assert abs(par.diag[k] - ser.diag[k]) <= 1e-6 * scale, (k, par.diag[k], ser.diag[k])
    assert np.isfinite([par.diag[k] for k in WORK]).all()
