"""The jump's curvature carried to the interface (surface_tension.interface_curvature = "parallel"):
the parallel-curve formula against a curve offset numerically, and the scene wiring.
docs/journal/convergence.md section 15."""
import math

import numpy as np
import pytest

from mpsmpi.effects.surface_tension.interface_curvature import (ParallelInterfacePressureJump,
                                                                  parallel_curve_curvature)
from mpsmpi.params import SceneError
from mpsmpi.scene import load_scene
from tools.static_curvature import lattice_disc, surface_kappa

PARALLEL = {"surface_tension.interface_curvature": "parallel"}


def _curvature(x, y, t):
    """Signed curvature of the closed plane curve (x(t), y(t)) by spectral derivatives (> 0 convex, CCW)."""
    k = np.fft.fftfreq(len(t), d=(t[1] - t[0]) / (2 * math.pi)) * 1j
    d = lambda f, m: np.real(np.fft.ifft(np.fft.fft(f) * k ** m))   # noqa: E731
    xd, yd, xdd, ydd = d(x, 1), d(y, 1), d(x, 2), d(y, 2)
    return (xd * ydd - yd * xdd) / (xd * xd + yd * yd) ** 1.5, xd, yd


@pytest.mark.parametrize("mode, eps", [(2, 0.05), (3, 0.05), (5, 0.02)])
def test_parallel_curve_curvature_of_a_perturbed_circle(mode, eps):
    # r = a (1 + eps cos n t) and the curve d outward of it along its normals: the formula's curvature of
    # the offset curve at each point equals the curvature of the offset curve measured on it
    a, d = 1.0, 0.05
    t = np.linspace(0, 2 * math.pi, 512, endpoint=False)
    r = a * (1 + eps * np.cos(mode * t))
    x, y = r * np.cos(t), r * np.sin(t)
    kc, xd, yd = _curvature(x, y, t)
    s = np.hypot(xd, yd)
    xs, ys = x + d * yd / s, y - d * xd / s        # outward normal of a CCW curve: (y', -x')/|.|
    ks, _, _ = _curvature(xs, ys, t)
    assert np.max(np.abs(parallel_curve_curvature(kc, d) - ks)) < 1e-8 * np.max(np.abs(ks))
    # and it is not the curvature read on the inner curve: the mode differs by about 2 d / a
    assert np.max(np.abs(kc - ks)) > 0.5 * d


def test_parallel_curve_of_circles_flat_and_concave():
    R, d = 2.0, 0.5
    assert parallel_curve_curvature(1 / R, d) == pytest.approx(1 / (R + d))
    assert parallel_curve_curvature(-1 / R, d) == pytest.approx(-1 / (R - d))
    assert parallel_curve_curvature(0.0, d) == 0.0
    # a concave radius inside the offset (a cusp of the parallel curve): left as it is
    assert parallel_curve_curvature(-4.0, d) == -4.0


def test_the_effect_holds_the_parallel_curvature_on_a_lattice_drop():
    from mpsmpi.stepper import Simulation

    pos = lattice_disc(1.0e-3, 1.0e-4, (0.0, 0.0))
    kappa = {}
    for name, over in (("fit", {}), ("parallel", PARALLEL)):
        sc = load_scene("jobs/droplet_mode2.toml", {"l0": 1.0e-4, **over})
        sim = Simulation(sc)
        eff = next(e for e in sim.effects if e.name == "surface_tension")
        assert isinstance(eff.coupling, ParallelInterfacePressureJump) == (name == "parallel")
        kappa[name] = surface_kappa(sim, eff, pos)
    (surf, k_fit), (surf_p, k_par) = kappa["fit"], kappa["parallel"]
    assert np.array_equal(surf, surf_p) and surf.sum() > 20
    assert np.allclose(k_par[surf], k_fit[surf] / (1 + k_fit[surf] * 0.5e-4), rtol=1e-12)
    assert np.mean(k_par[surf]) < np.mean(k_fit[surf])


def test_interface_curvature_needs_the_interface_condition_and_2d():
    sc = load_scene("jobs/droplet_mode2.toml", PARALLEL)
    assert sc.surface_tension.interface_curvature == "parallel"
    assert load_scene("jobs/droplet_mode2.toml").surface_tension.interface_curvature == "fit"
    with pytest.raises(SceneError) as e:
        load_scene("jobs/droplet_mode2.toml", {**PARALLEL, "surface_tension.surface_condition": "particle"})
    assert "surface_tension.interface_curvature" in str(e.value)


def test_interface_curvature_is_refused_in_3d():
    with pytest.raises(SceneError) as e:
        load_scene("jobs/3d/droplet_mode2.toml", {**PARALLEL, "surface_tension.surface_condition": "interface"})
    assert "surface_tension.interface_curvature" in str(e.value) and "2D only" in str(e.value)
