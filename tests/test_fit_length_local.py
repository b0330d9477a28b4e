"""``surface_tension.fit_length = "local"``: the height fit's radius from each
particle's own curvature (docs/journal/convergence.md 13)."""
import dataclasses

import numpy as np
import pytest

from mpsmpi.params import SceneError
from mpsmpi.runner import Simulation
from mpsmpi.scene import load_scene
from tools.static_curvature import SCENE, lattice_disc, surface_kappa

L0 = 5.0e-5


def _mean_kappa_R(R_l0, fit_length, length_l0=20):
    """Mean fitted kappa R over the flagged particles of a lattice disc of R_l0 l0, curvature_length length_l0 l0."""
    sc = load_scene(SCENE, {"l0": L0, "surface_tension.curvature": "height_fit",
                            "surface_tension.curvature_length": length_l0 * L0,
                            "surface_tension.fit_length": fit_length})
    sc = sc.replace(fluids=(dataclasses.replace(sc.fluids[0], velocity_field=None),))
    sim = Simulation(sc)
    eff = next(e for e in sim.effects if e.name == "surface_tension")
    flags, kappa = surface_kappa(sim, eff, lattice_disc(R_l0 * L0, L0, (0.0, 0.0)))
    return float(np.mean(kappa[flags])) * R_l0 * L0


def test_a_drop_curved_more_than_the_length_is_read_at_its_own_radius():
    # a disc of 8 l0 read with the radius sized for 20 l0 (h = 11.3 l0, beyond the disc's radius): the
    # scene's fit reads kappa R = 1.40; the local one shrinks h to ~ 1.2 (l0 R^3)^(1/4) = 5.7 l0: 0.98
    assert abs(_mean_kappa_R(8, "scene") - 1.0) > 0.3
    assert abs(_mean_kappa_R(8, "local") - 1.0) < 0.05


def test_fit_length_applies_to_the_height_fit_only():
    assert load_scene(SCENE).surface_tension.fit_length == "scene"
    with pytest.raises(SceneError) as e:
        load_scene(SCENE, {"surface_tension.fit_length": "local"})
    assert "surface_tension.fit_length" in str(e.value)
    with pytest.raises(SceneError):
        load_scene("jobs/droplet_mode2.toml", {"surface_tension.fit_length": "nearby"})
