"""3D geometry: lattice constants, filled shapes, walls with wall/dummy layers and
normals, the 3D mode-n start velocity (issue 7, step 1)."""
import math
import tomllib

import numpy as np
import pytest

from mpsmpi.context import Context
from mpsmpi.geometry import build_particles, fluid_particles, mode_velocity, solid_harmonic, wall_particles
from mpsmpi.kernels import DUMMY, FLUID, WALL
from mpsmpi.kernels.neighbours import build_neighbour_list
from mpsmpi.kernels.operators import lattice_constants, number_density
from mpsmpi.lattice_sums import flat_surface_count, interior_count
from mpsmpi.scene import SceneError, parse_scene, set_dotted


def scene3d(**over):
    """A small valid 3D tank scene as a dict (dotted keys in ``over`` are set)."""
    data = {
        "name": "pool3d", "dim": 3, "l0": 0.01,
        "domain": {"lo": [-0.1, -0.1, -0.1], "hi": [0.3, 0.2, 0.3]},
        "time": {"t_end": 0.01, "dt_max": 1e-3},
        "gravity": {"g": [0.0, 0.0, -9.81]},
        "pressure": {"source": "mixed", "relaxation": 0.01},
        "fluid": [{"shape": "box", "lo": [0.0, 0.0, 0.0], "hi": [0.2, 0.1, 0.1]}],
        "wall": [{"shape": "tank", "lo": [0.0, 0.0, 0.0], "hi": [0.2, 0.1, 0.2]}],
    }
    for k, v in over.items():
        data = set_dotted(data, k, v)
    return data


# SPEC.md, "Reference values for tests": d = 3 rows of the lattice-sum table
@pytest.mark.parametrize("re, n0, lam, count", [(2.1, 14.4186, 1.7017, 32), (3.1, 54.321, 3.2434, 122)])
def test_3d_lattice_constants_match_the_spec_table(re, n0, lam, count):
    got_n0, got_lam, got_count = lattice_constants(3, re)
    assert got_n0 == pytest.approx(n0, abs=6e-4)
    assert got_lam == pytest.approx(lam, abs=6e-4)
    assert got_count == count


def test_3d_flat_surface_count_is_75_of_122():
    assert interior_count(3, 3.1) == 122
    assert flat_surface_count(3, 3.1) == 75


def test_context_of_a_3d_scene_uses_the_cubic_lattice():
    sc = parse_scene(scene3d())
    ctx = Context.from_scene(sc)
    assert ctx.dim == 3
    assert ctx.n0 == pytest.approx(14.4186, abs=6e-4)
    assert ctx.count0 == 32
    assert ctx.lam / sc.l0 ** 2 == pytest.approx(3.2434, abs=6e-4)   # re_lap = 3.1 l0


def _has_image(pos, image, tol):
    key = {tuple(k) for k in np.round(pos / tol).astype(np.int64)}
    return all(tuple(k) in key for k in np.round(image / tol).astype(np.int64))


def test_sphere_is_filled_symmetrically_about_its_centre():
    sc = parse_scene(scene3d(**{"fluid": [{"shape": "sphere", "center": [0.1, 0.05, 0.12], "radius": 0.1}],
                                "wall": [], "domain.hi": [0.3, 0.3, 0.3], "l0": 0.01}))
    f = sc.fluids[0]
    assert f.shape == "circle" and f.semi_axes == (0.1, 0.1, 0.1)
    pos, vel = fluid_particles(f, sc.l0)
    c = np.array(f.center)
    # R / l0 = 10: about 4/3 pi 10^3 = 4189 particles
    assert abs(len(pos) - 4.0 / 3.0 * math.pi * 1000) < 0.02 * 4189
    assert np.all(np.linalg.norm(pos - c, axis=1) <= 0.1 + 1e-12)
    assert np.allclose(pos.mean(axis=0), c, atol=1e-12)
    tol = 1e-3 * sc.l0
    for a in range(3):                      # mirror images about each coordinate plane through c
        img = pos.copy()
        img[:, a] = 2 * c[a] - img[:, a]
        assert _has_image(pos, img, tol)
    assert _has_image(pos, 2 * c - pos, tol)
    # on the cubic lattice: spacing l0 in every axis
    assert np.allclose(np.diff(np.unique(np.round(pos[:, 2] / tol) * tol)), sc.l0)
    assert np.all(vel == 0)


def test_ellipsoid_lies_inside_its_semi_axes():
    f = parse_scene(scene3d(**{"fluid": [{"shape": "ellipsoid", "center": [0.1, 0.05, 0.1],
                                          "semi_axes": [0.08, 0.05, 0.04]}]})).fluids[0]
    pos, _ = fluid_particles(f, 0.01)
    q = (((pos - np.array(f.center)) / np.array(f.semi_axes)) ** 2).sum(axis=1)
    assert np.all(q <= 1 + 1e-12)
    assert abs(len(pos) - 4 / 3 * math.pi * 8 * 5 * 4) < 0.08 * 4 / 3 * math.pi * 160
    assert np.ptp(pos[:, 0]) > np.ptp(pos[:, 1]) > np.ptp(pos[:, 2])


def test_box_fills_lo_hi_with_half_spacing_offsets():
    f = parse_scene(scene3d()).fluids[0]
    pos, _ = fluid_particles(f, 0.01)
    assert len(pos) == 20 * 10 * 10
    assert np.allclose(pos.min(axis=0), 0.005) and np.allclose(pos.max(axis=0), [0.195, 0.095, 0.095])


def test_3d_tank_has_bottom_and_four_sides_with_wall_and_dummy_layers():
    sc = parse_scene(scene3d())
    w = sc.walls[0]
    pos, kind, normal = wall_particles(w, sc.l0, 3)
    lo, hi, l0 = np.array(w.lo), np.array(w.hi), sc.l0
    t = 4 * l0
    # every wall node lies in the shell [lo - t, hi + t] minus the inner region, open at the top
    assert np.all(pos >= lo - t) and np.all(pos[:, :2] <= hi[:2] + t) and np.all(pos[:, 2] <= hi[2])
    inside = np.all((pos > lo) & (pos < hi), axis=1)
    assert not inside.any()
    # count: outer box minus inner box, both to the top of the tank
    outer = (20 + 8) * (10 + 8) * (20 + 4)
    assert len(pos) == outer - 20 * 10 * 20
    depth = np.maximum(np.maximum(lo - pos, 0), np.maximum(pos - hi, 0))
    depth[:, 2] = np.maximum(lo[2] - pos[:, 2], 0)
    depth = depth.max(axis=1)
    assert np.all(kind[depth < 2 * l0] == WALL) and np.all(kind[depth > 2 * l0] == DUMMY)
    assert (kind == WALL).sum() > 0 and (kind == DUMMY).sum() > 0
    # normals: unit, into the free region
    assert np.allclose(np.linalg.norm(normal, axis=1), 1.0)
    bottom = (pos[:, 2] < 0) & np.all((pos[:, :2] > lo[:2]) & (pos[:, :2] < hi[:2]), axis=1)
    assert np.allclose(normal[bottom], [0, 0, 1])
    side_y = (pos[:, 1] > hi[1]) & (pos[:, 2] > 0) & (pos[:, 0] > lo[0]) & (pos[:, 0] < hi[0])
    assert np.allclose(normal[side_y], [0, -1, 0])
    # a bottom corner of three faces gets the (1,1,1)/sqrt(3) bisector
    corner = np.all(np.isclose(pos, lo - 0.5 * l0), axis=1)
    assert corner.sum() == 1 and np.allclose(normal[corner], np.ones(3) / math.sqrt(3))


def test_3d_floor_and_box_walls():
    sc = parse_scene(scene3d(**{"wall": [{"shape": "floor", "lo": [0.0, 0.0, 0.0], "hi": [0.2, 0.1, 0.2]}]}))
    pos, kind, normal = wall_particles(sc.walls[0], sc.l0, 3)
    assert len(pos) == 20 * 10 * 4 and (kind == WALL).sum() == 20 * 10 * 2
    assert np.all(pos[:, 2] < 0) and np.allclose(normal, [0, 0, 1])
    sc = parse_scene(scene3d(**{"wall": [{"shape": "box", "lo": [0.0, 0.0, 0.0], "hi": [0.2, 0.1, 0.15]}],
                                "domain.hi": [0.3, 0.2, 0.3]}))
    pos, kind, normal = wall_particles(sc.walls[0], sc.l0, 3)
    assert len(pos) == 28 * 18 * 23 - 20 * 10 * 15
    top = (pos[:, 2] > 0.15) & np.all((pos[:, :2] > 0) & (pos[:, :2] < [0.2, 0.1]), axis=1)
    assert np.allclose(normal[top], [0, 0, -1])


def test_interior_fluid_of_a_3d_tank_has_the_lattice_pnd():
    sc = parse_scene(scene3d())
    pos, vel, kind, normal = build_particles(sc)
    nf = int((kind == FLUID).sum())
    assert nf == 2000 and np.all(kind[:nf] == FLUID)
    ptr, idx = build_neighbour_list(pos, np.arange(len(pos)), len(pos), 2.1 * sc.l0)
    pnd = np.zeros(len(pos))
    number_density(pos, kind, ptr, idx, 2.1 * sc.l0, np.array([True, True, True]), pnd)
    n0 = lattice_constants(3, 2.1)[0]
    # fluid next to the walls and bottom sees the wall layers as a continued lattice
    below_top = kind == FLUID
    below_top &= pos[:, 2] < 0.1 - 2.1 * sc.l0
    assert np.allclose(pnd[below_top], n0)
    # wall particles of the first layer, away from the open top, too
    inner_wall = (kind == WALL) & (pos[:, 2] < 0.1 - 2.1 * sc.l0)
    assert np.allclose(pnd[inner_wall], n0)


def test_3d_fluid_overlapping_a_wall_is_a_scene_error():
    sc = parse_scene(scene3d(**{"fluid": [{"shape": "box", "lo": [-0.02, 0.0, 0.0], "hi": [0.1, 0.1, 0.1]}]}))
    with pytest.raises(SceneError, match="fluid overlaps a wall"):
        build_particles(sc)


def test_overlapping_fluid_shapes_are_one_line_naming_fluid():
    # two boxes sharing lattice nodes: "file: fluid: fluid shapes overlap", one line
    sc = parse_scene(scene3d(**{"fluid": [{"shape": "box", "lo": [0.0, 0.0, 0.0], "hi": [0.2, 0.1, 0.1]},
                                          {"shape": "box", "lo": [0.0, 0.0, 0.0], "hi": [0.1, 0.1, 0.1]}]}),
                     "two.toml")
    with pytest.raises(SceneError) as e:
        build_particles(sc)
    assert str(e.value) == "two.toml: fluid: fluid shapes overlap"


def test_3d_mode2_velocity_closed_form_and_pole_speed():
    rng = np.random.default_rng(1)
    c = np.array([0.1, -0.2, 0.3])
    R, U = 0.5, 0.07
    pos = c + rng.uniform(-R, R, (200, 3))
    v = mode_velocity(pos, c, R, 2, U)
    x = pos - c
    assert np.allclose(v, U / R * np.column_stack([x[:, 0], -x[:, 1] / 2, -x[:, 2] / 2]))
    pole = mode_velocity(np.array([c + [R, 0, 0], c + [0, R, 0]]), c, R, 2, U)
    assert np.allclose(pole[0], [U, 0, 0])              # u_r = U at the pole
    assert np.allclose(pole[1], [0, -U / 2, 0])          # P_2(0) = -1/2 on the equator


@pytest.mark.parametrize("n", [2, 3, 4])
def test_3d_mode_n_velocity_is_a_harmonic_axisymmetric_potential_flow(n):
    from numpy.polynomial.legendre import legval

    rng = np.random.default_rng(n)
    xi = rng.uniform(-1, 1, (50, 3))
    S, g = solid_harmonic(xi, n)
    r = np.linalg.norm(xi, axis=1)
    assert np.allclose(S, r ** n * legval(xi[:, 0] / r, [0] * n + [1]))
    h = 1e-5
    div = 0.0
    for a in range(3):
        e = np.zeros(3)
        e[a] = h
        gp = solid_harmonic(xi + e, n)[1]
        gm = solid_harmonic(xi - e, n)[1]
        div = div + (gp[:, a] - gm[:, a]) / (2 * h)
        num = (solid_harmonic(xi + e, n)[0] - solid_harmonic(xi - e, n)[0]) / (2 * h)
        assert np.allclose(num, g[:, a], atol=1e-7)
    assert np.allclose(div, 0.0, atol=1e-5)
    v = mode_velocity(np.array([[1.0, 0, 0]]), np.zeros(3), 1.0, n, 2.0)
    assert np.allclose(v, [[2.0, 0, 0]])                 # u_r = U at the pole for every n
    # rotating about the x axis rotates the velocity
    rot = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)
    assert np.allclose(mode_velocity(xi @ rot.T, np.zeros(3), 1.0, n, 1.0),
                       mode_velocity(xi, np.zeros(3), 1.0, n, 1.0) @ rot.T)


def test_3d_sphere_with_mode_velocity_field_from_a_scene():
    sc = parse_scene(scene3d(**{"fluid": [{"shape": "sphere", "center": [0.1, 0.05, 0.1], "radius": 0.05,
                                           "velocity_field": {"mode": 2, "amplitude": 0.1}}], "wall": []}))
    pos, vel, kind, _ = build_particles(sc)
    x = pos - np.array([0.1, 0.05, 0.1])
    assert np.allclose(vel, 0.1 / 0.05 * x * [1, -0.5, -0.5])
    assert np.allclose(vel.mean(axis=0), 0.0, atol=1e-14)   # a symmetric lattice: no net momentum


def test_2d_mode_velocity_unchanged():
    pos = np.array([[1.0, 0.5], [0.2, -0.3]])
    v = mode_velocity(pos, np.zeros(2), 1.0, 2, 1.0)
    assert np.allclose(v, [[1.0, -0.5], [0.2, 0.3]])
    v3 = mode_velocity(pos, np.zeros(2), 1.0, 3, 1.0)     # Re/Im of z^2
    z = pos[:, 0] + 1j * pos[:, 1]
    assert np.allclose(v3[:, 0], (z ** 2).real) and np.allclose(v3[:, 1], -(z ** 2).imag)


def test_a_turned_2d_mode_is_the_aligned_one_rotated():
    # velocity_field.angle = alpha: v_alpha(Q p) = Q v_0(p), Q the rotation by alpha
    rng = np.random.default_rng(3)
    p = rng.uniform(-1, 1, (50, 2))
    a = math.radians(45.0)
    Q = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    for n in (2, 3, 4):
        assert np.allclose(mode_velocity(p @ Q.T, np.zeros(2), 1.0, n, 0.7, a),
                           mode_velocity(p, np.zeros(2), 1.0, n, 0.7) @ Q.T, atol=1e-14)
    # angle 0 takes the aligned path: the same bits
    assert np.array_equal(mode_velocity(p, np.zeros(2), 1.0, 2, 0.7, 0.0), mode_velocity(p, np.zeros(2), 1.0, 2, 0.7))


def test_a_fluid_key_can_be_set_by_its_block_index_and_the_angle_is_2d_only():
    with open("jobs/droplet_mode2.toml", "rb") as fh:
        data = tomllib.load(fh)
    turned = set_dotted(data, "fluid[0].velocity_field.angle", 45.0)
    assert parse_scene(turned, "x.toml").fluids[0].velocity_field.angle == 45.0
    assert parse_scene(data, "x.toml").fluids[0].velocity_field.angle == 0.0
    with pytest.raises(KeyError, match=r"no fluid\[1\]"):
        set_dotted(data, "fluid[1].velocity_field.angle", 45.0)
    with open("jobs/3d/droplet_mode2.toml", "rb") as fh:
        d3 = set_dotted(tomllib.load(fh), "fluid[0].velocity_field.angle", 45.0)
    with pytest.raises(SceneError, match=r"velocity_field\.angle.*2D"):
        parse_scene(d3, "x.toml")
