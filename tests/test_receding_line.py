"""Issue 26, the particles a receding line leaves on the wall: ``[wetting] band_weight``
(the Young term's psi by the distance from the contact-line particle) and
``[wetting] wall_pressure`` (the surface rows' wall term pushes, never pulls)."""
import numpy as np
import pytest

from mpsmpi.kernels.line_particle import line_distance_weight
from mpsmpi.kernels.operators import gradient_scalar_rows, repulsive_wall_gradient_rows
from mpsmpi.scene import parse_scene
from tests.helpers import assert_refused, brute_force_lists, scene_dict

WET = {"surface_tension.sigma": 0.0728, "surface_tension.smoothing_filter": "average", "wetting.contact_angle": 120.0}
BAND = 3.1      # re_st, l0


def test_the_line_weight_falls_from_the_line_particle_and_vanishes_without_one():
    """psi = 2 (1 - s/band)/band, s the distance to the nearest line particle: a flat
    first layer (l0 = 1) with its line particle at x = 0 and band particles at s = 0,
    1, 2, 3 (and 4, beyond the band); a second patch 10 l0 away with no line particle
    gets psi = 0; a particle not selected keeps its value."""
    pos = np.array([[0.0, 0.5], [-1.0, 0.5], [-2.0, 0.5], [-3.0, 0.5], [-4.0, 0.5], [-14.0, 0.5], [-15.0, 0.5]])
    line = np.array([True, False, False, False, False, False, False])
    sel = np.array([True, True, True, True, True, True, False])
    ptr, idx = brute_force_lists(pos, len(pos), BAND + 1.0)
    psi = np.full(len(pos), 7.0)
    line_distance_weight(pos, ptr, idx, line, sel, BAND, psi)
    expect = [2 * (1 - s / BAND) / BAND for s in (0.0, 1.0, 2.0, 3.0)]
    assert psi[:4] == pytest.approx(expect)
    assert psi[0] > psi[1] > psi[2] > psi[3] > 0          # the line particle carries the most
    assert psi[4] == 0.0 and psi[5] == 0.0               # beyond the band / no line within it
    assert psi[6] == 7.0


def test_the_line_weight_integrates_to_one_along_an_interface_from_the_line():
    """On an interface sampled finely (spacing 0.01 l0) from its line particle, in any
    direction (along the wall, up it, at 120 deg), sum psi ds -> 1."""
    ds = 0.01
    for ang in (0.0, 90.0, 120.0):
        t = np.array([np.cos(np.radians(ang)), np.sin(np.radians(ang))])
        pos = np.array([k * ds * t for k in range(int(BAND / ds) + 5)])
        line = np.zeros(len(pos), np.bool_)
        line[0] = True
        # only the line particle's own neighbours are needed: list every point against it
        ptr = np.arange(len(pos) + 1, dtype=np.int64)
        idx = np.zeros(len(pos), np.int64)
        psi = np.zeros(len(pos))
        line_distance_weight(pos, ptr, idx, line, np.ones(len(pos), np.bool_), BAND, psi)
        assert psi.sum() * ds == pytest.approx(1.0, abs=0.01)


def _wall_patch(p_fluid, p_wall):
    """One fluid particle sunk 0.3 l0 into the pocket between wall particles (l0 = 1),
    a fluid neighbour beside it, two wall rows; pressures as given."""
    fluid = np.array([[0.0, 0.2], [-1.0, 0.5]])
    wall = np.array([[x, -(k + 0.5)] for k in range(2) for x in (-2.5, -1.5, -0.5, 0.5, 1.5, 2.5)])
    pos = np.vstack([fluid, wall])
    kind = np.r_[np.zeros(2, np.int8), np.ones(len(wall), np.int8)]
    phi = np.r_[p_fluid, np.full(len(wall), p_wall)]
    return pos, kind, phi


@pytest.mark.parametrize("p_wall, pulls", [(100.0, True), (900.0, False)])
def test_a_repulsive_wall_never_draws_a_surface_particle_in(p_wall, pulls):
    """The particle at 500 Pa (its Laplace pressure) over walls at 100 Pa: the signed
    gradient's wall part points up (grad P > 0 upwards: the particle is drawn into the
    wall), the repulsive one is 0; over walls at 900 Pa both are the same push."""
    pos, kind, phi = _wall_patch([500.0, 500.0], p_wall)
    ptr, idx = brute_force_lists(pos, 1, 2.1)
    signed = np.zeros((1, 2))
    gradient_scalar_rows(np.array([0]), pos, kind, ptr, idx, phi, 2.1, 1.0, np.array([False, True, False]), False,
                         signed)
    rep = np.zeros((1, 2))
    repulsive_wall_gradient_rows(np.array([0]), pos, kind, ptr, idx, phi, 2.1, 1.0, rep)
    if pulls:
        assert signed[0, 1] > 0 and np.all(rep == 0.0)      # -grad P / rho points down: into the wall
    else:
        assert signed[0, 1] < 0 and rep == pytest.approx(signed)


def test_the_keys_default_to_todays_and_are_checked():
    sc = parse_scene(scene_dict(**WET))
    assert sc.wetting.band_weight == "particle" and sc.wetting.wall_pressure == "signed"
    sc = parse_scene(scene_dict(**{**WET, "wetting.band_weight": "line", "wetting.wall_pressure": "repulsive"}))
    assert sc.wetting.band_weight == "line" and sc.wetting.wall_pressure == "repulsive"


@pytest.mark.parametrize("over, key, reason", [
    ({"wetting.band_weight": "height"}, "wetting.band_weight", "must be one of"),
    ({"wetting.wall_pressure": "none"}, "wetting.wall_pressure", "must be one of"),
    ({"wetting.band_weight": "line", "surface_tension.coupling": "force"}, "wetting.band_weight",
     "coupling = 'pressure'"),
    ({"wetting.wall_pressure": "repulsive", "pressure.surface_gradient": "corrected"}, "wetting.wall_pressure",
     "surface_gradient = 'standard'"),
])
def test_bad_values_name_the_key(over, key, reason):
    assert_refused(scene_dict(**{**WET, **over}), key, reason)
