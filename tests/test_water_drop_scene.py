"""jobs/water_drop.toml (docs/journal/convergence.md 12): the converging set of
jobs/droplet_mode2.toml at nu = 1e-6, plus the flag hysteresis and the
collision, two keys that must not act on the lattice start (so that they do
not move the drop's period; measured over 3 periods in journal 12.4)."""
import numpy as np

from mpsmpi.scene import load_scene
from mpsmpi.stepper import Simulation

WATER = "jobs/water_drop.toml"
SET = ("viscosity.form", "surface_tension.curvature", "surface_tension.curvature_length",
       "surface_tension.surface_condition", "pressure.source", "pressure.relaxation_time",
       "pressure.surface_gradient")


def _get(sc, dotted):
    obj = sc
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def test_the_water_drop_runs_the_converging_set_of_the_mode2_drop():
    water, mode2 = load_scene(WATER), load_scene("jobs/droplet_mode2.toml")
    for key in SET:
        assert _get(water, key) == _get(mode2, key), key
    assert water.viscosity.nu == 1e-6
    assert water.surface.beta_leave == 0.99
    assert water.collision.distance == 0.75


def _run(over, steps):
    sim = Simulation(load_scene(WATER, {"time.t_end": 1.0, **over}))
    for _ in range(steps):
        sim.step()
    order = np.argsort(sim.parts.gid)
    return sim.parts.pos[order], sim.parts.vel[order], sim.diag


def test_hysteresis_and_collision_do_not_act_on_the_start():
    """40 steps at R/l0 = 10: with and without the two keys the same to the bit (no pair
    within 0.75 l0 approaches, no surface particle's n passes beta n0); at 1.0 l0 the
    collision acts on the lattice's own neighbours at l0 (the test can fail)."""
    coarse = {"l0": 1.0e-4, "surface_tension.curvature_length": 1.0e-3}
    p1, v1, d1 = _run(coarse, 40)
    p0, v0, _ = _run({**coarse, "surface.beta_leave": 0.0, "collision.distance": 1e-6}, 40)
    assert d1["collisions"] == 0
    assert np.array_equal(p1, p0) and np.array_equal(v1, v0)
    p2, _, _ = _run({**coarse, "collision.distance": 1.0}, 40)
    assert not np.array_equal(p2, p0)
