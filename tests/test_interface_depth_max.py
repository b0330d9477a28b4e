"""``surface_tension.interface_depth_max``: the interface condition's depth
limit that lets two touching drops merge (docs/journal/convergence.md 13)."""
import numpy as np
import pytest
from mpi4py import MPI

from mpsmpi.params import SceneError
from mpsmpi.scene import load_scene

SCENE = "jobs/merging_drops.toml"


def _max_speed(tmp_path, depth_max, steps=12):
    """Largest fluid speed (m/s) over ``steps`` steps of the touching pair with the given depth limit."""
    from mpsmpi.output import open_frames
    from mpsmpi.pressure_poisson import PPESolveError
    from mpsmpi.runner import run
    from mpsmpi.stepper import DivergenceError

    sc = load_scene(SCENE, {"surface_tension.interface_depth_max": depth_max, "output.every": 1.0e-9})
    try:
        _, path = run(sc, tmp_path / f"pair_{depth_max}.h5", MPI.COMM_SELF, progress=False, max_steps=steps)
    except (DivergenceError, PPESolveError):   # a diverged run (the unlimited depth): its last good frame is kept
        path = next(tmp_path.glob(f"pair_{depth_max}.h5*"))
    v = open_frames(path).velocity.values
    return float(np.nanmax(np.linalg.norm(v, axis=-1)))


def test_the_limit_keeps_the_closing_neck_from_diverging(tmp_path):
    # unlimited, the crevice particles' depth reads the other drop (7.7 l0) and the speed runs away within
    # 8 steps (43 m/s measured); limited to one l0 the pair starts to merge at below 0.3 m/s
    assert _max_speed(tmp_path, 0.0) > 5.0
    assert _max_speed(tmp_path, 1.0) < 0.5


def test_the_limit_applies_to_the_interface_condition_only():
    assert load_scene(SCENE).surface_tension.interface_depth_max == 1.0
    with pytest.raises(SceneError) as e:
        load_scene(SCENE, {"surface_tension.surface_condition": "particle"})
    assert "surface_tension.interface_depth_max" in str(e.value)
