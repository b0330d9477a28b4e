"""The generalized Navier boundary condition (wetting.model = "gnbc", issue 26):
its scene keys, the model chosen once, and its two kernels on hand-made pairs."""
import math

import numpy as np
import pytest

from mpsmpi.kernels.navier_slip import band_slip, young_traction
from mpsmpi.scene import SceneError, parse_scene
from tests.helpers import scene_dict

WET = {"surface_tension.sigma": 0.0728, "surface_tension.smoothing_filter": "average", "wetting.contact_angle": 60.0}


def _pair(l0=1.0):
    """A fluid particle (0) one spacing above a floor particle (1) of normal +y."""
    pos = np.array([[0.0, l0], [0.0, 0.0]])
    kind = np.array([0, 1], np.int8)
    wall_normal = np.array([[0.0, 0.0], [0.0, 1.0]])
    ptr = np.array([0, 1, 2], np.int64)
    idx = np.array([1, 0], np.int64)
    return pos, kind, wall_normal, ptr, idx


def test_the_gnbc_is_a_model_chosen_once():
    from mpsmpi.context import Context
    from mpsmpi.effects.surface_tension import SurfaceTension

    for model, cls in (("young", "YoungContactLine"), ("gnbc", "NavierContactLine")):
        sc = parse_scene(scene_dict(**{**WET, "wetting.model": model}))
        eff = SurfaceTension(sc.surface_tension, sc, Context.from_scene(sc))
        assert type(eff.contact_line).__name__ == cls
    assert parse_scene(scene_dict(**WET)).wetting.model == "young"


@pytest.mark.parametrize("over, key, reason", [
    ({"wetting.slip_length": 2.0}, "wetting.slip_length", "applies to model = 'gnbc' only"),
    ({"wetting.model": "gnbc", "surface_tension.coupling": "force"}, "wetting.model", "coupling = 'pressure'"),
    ({"wetting.model": "gnbc", "wetting.slip_band": 9.0}, "wetting.slip_band", "must be <= 4"),
    ({"wetting.model": "navier"}, "wetting.model", "must be one of"),
])
def test_bad_gnbc_keys_name_the_key(over, key, reason):
    with pytest.raises(SceneError) as e:
        parse_scene(scene_dict(**{**WET, **over}), "s.toml")
    assert f"s.toml: {key}:" in str(e.value)
    assert reason in str(e.value)


def test_young_traction_pushes_along_the_wall_by_the_uncompensated_young_stress():
    """theta_d = 90 deg on a 60 deg wall: sigma (cos 60 - cos 90) = sigma/2 per unit
    length outwards (the wall-plane part of the interface normal: the line
    advances), none at theta0, inwards below it (the line recedes); the
    wall-normal velocity is untouched."""
    pos, kind, wn, ptr, idx = _pair()
    psi = np.array([2.0, 0.0])
    nfit = np.array([[math.sqrt(0.5), math.sqrt(0.5)], [0.0, 0.0]])    # outward, tilted: only +x counts
    for theta_d, sign in ((90.0, 1.0), (60.0, 0.0), (30.0, -1.0)):
        vel = np.zeros((2, 2))
        young_traction(pos, kind, wn, ptr, idx, nfit, psi, np.radians([theta_d, 0.0]), 0.5, 3.0, 0.01, 3.1, 1.0,
                       vel)
        du = 0.01 * 3.0 * (0.5 - math.cos(math.radians(theta_d))) * 2.0
        assert vel[0, 0] == pytest.approx(du, abs=1e-15) and vel[0, 1] == 0.0
        assert np.sign(round(vel[0, 0], 12)) == sign
        assert not vel[1].any()


def test_band_slip_takes_the_wall_shear_out_and_puts_navier_friction_in():
    pos, kind, wn, ptr, idx = _pair()
    vel = np.array([[3.0, 4.0], [0.0, 0.0]])
    wall_visc = np.array([[1.0, 2.0], [0.0, 0.0]])
    for first, expect in ((True, -1.0 - 0.5 * 3.0), (False, -1.0)):
        acc = np.zeros((2, 2))
        band_slip(pos, kind, wn, ptr, idx, vel, wall_visc, np.array([True, False]), np.array([first, False]), 0.5,
                  3.1, 1.0, acc)
        assert acc[0] == pytest.approx([expect, 0.0])     # the wall-normal parts kept
        assert not acc[1].any()


@pytest.mark.mpi
@pytest.mark.slow
def test_gnbc_and_the_flow_speed_agree_on_1_and_2_ranks():
    """The GNBC's slip band (a halo exchange of the line flags) and the shifting's
    "flow" speed (reduced over the ranks): a 60 deg drop, R/l0 = 10, moved to
    x in [0, 2] mm so that the slab edge falls near it, 30 steps on 1 and 2 ranks."""
    from mpsmpi.scene import read_toml, set_dotted
    from tests.helpers import compare_rank_counts

    path = "jobs/wetting_spread.toml"
    data, text = read_toml(path)
    for k, v in {"l0": 1e-4, "domain.lo": [-3e-3, -1e-3], "shifting.wall_band": 1.0, "wetting.model": "gnbc",
                 "shifting.speed": "flow"}.items():
        data = set_dotted(data, k, v)
    data["fluid"][0]["center"] = [1.0e-3, 0.0]
    data["fluid"][0]["clip_lo"] = [0.0, 0.0]
    compare_rank_counts(parse_scene(data, path, text), 30)


def test_the_csf_wetting_cases_record_the_angle_change_at_half_the_step(monkeypatch, tmp_path):
    """make validate's dt/2 records: the second run gets dt_max = t_end / steps / 2 on
    as many ranks, and |change| <= 1 deg decides passed (last frame and late mean)."""
    import analysis.contact_angles as ca

    from mpsmpi.harness import cases, validate
    from mpsmpi.scene import load_scene

    csf = [c for c in validate.CASES["wetting_spread"] if "model=csf" in c.name]
    assert len(csf) == 7 and all(isinstance(c.measure, validate.partial) for c in csf)
    angles = {"a.h5": (61.0, 60.5), "a_dt2.h5": (61.8, 62.0)}       # last frame, late mean

    def measure(sc, path):
        last, late = angles[path.name]
        return {"angle": last, "angle_error": last - 60.0, "angle_apex": last, "angle_late_mean": late,
                "angle_late_min": late - 1.0, "angle_late_max": late + 2.5, "angle_all_points": last,
                "angle_circle_lower": last, "n_left_out": 0, "centroid_height_late_range": 0.0,
                "wetted_length": 57.5 * 5e-5, "wetted_length_cap": 56.3 * 5e-5}

    runs = []
    monkeypatch.setattr(ca, "measure_contact_angle", measure)
    monkeypatch.setattr(validate, "run_info", lambda p: {"l0": 5e-5, "particles": 1, "ranks": 2, "steps": 6000,
                                                         "wall_s": 1.0})
    monkeypatch.setattr(cases, "run_scene", lambda scene, out, np_, over, extra=(): runs.append((out, np_, over))
                        or (0, 0.0, ""))
    over = {"wetting.contact_angle": 60.0}
    sc = load_scene("jobs/wetting_spread.toml", over)
    recs = validate.wetting_spread_dt_halved("w[theta0=60,model=csf]", sc, tmp_path / "a.h5",
                                             "jobs/wetting_spread.toml", over)
    assert runs == [(tmp_path / "a_dt2.h5", 2, {**over, "time.dt_max": 0.5 * sc.time.t_end / 6000})]
    half = [r for r in recs if "dt/2" in r["quantity"]]
    assert [(r["error"], r["passed"]) for r in half] == [(pytest.approx(0.8), True), (pytest.approx(1.5), False)]
    # issue 26's records of the first run: angles to 3 deg, the foot to 1 l0, the late swing to 3 deg
    by_quantity = {r["quantity"]: r for r in recs}
    angle = by_quantity["equilibrium contact angle (deg), Young-Laplace fit"]
    assert angle["target"] == 3.0 and angle["passed"]
    assert by_quantity["equilibrium contact angle (deg), Young-Laplace fit, late mean"]["passed"]
    foot = by_quantity["wetted length (l0) vs the equilibrium Young-Laplace cap of the drop's area"]
    assert foot["error"] == pytest.approx(1.2) and not foot["passed"]
    swing = by_quantity["contact angle swing (deg) over the last fifth of the run, max - min"]
    assert swing["measured"] == pytest.approx(3.5) and not swing["passed"]


def test_every_csf_wetting_case_has_a_floor_longer_than_its_equilibrium_foot():
    """The 10 deg drop's equilibrium foot (the Young-Laplace cap of its area at Bond 0.13) is 7.8 mm: its case
    runs on a wider floor, the other angles on the scene's 5.6 mm."""
    import math

    from analysis.contact_angle import young_laplace_profile_2d
    from mpsmpi.harness import validate
    from mpsmpi.scene import load_scene

    for c in validate.CASES["wetting_spread"]:
        if "model=csf" not in c.name:
            continue
        sc = load_scene(c.scene, c.overrides)
        area = 0.5 * math.pi * sc.fluids[0].semi_axes[0] ** 2     # the half disc on the floor
        x, _ = young_laplace_profile_2d(sc.wetting.contact_angle, area, sc.surface_tension.sigma,
                                        sc.material.density, -sc.gravity.g[-1])
        floor = sc.walls[0].hi[0] - sc.walls[0].lo[0]
        assert x[-1] - x[0] < floor - 10 * sc.l0, f"{c.name}: foot {x[-1] - x[0]:.4g} m on a {floor:.4g} m floor"
        assert sc.domain_lo[0] < sc.walls[0].lo[0] and sc.walls[0].hi[0] < sc.domain_hi[0]


def test_the_receding_drop_record_needs_its_angle_and_a_clean_wall(monkeypatch, tmp_path):
    import analysis.contact_angles as ca

    from mpsmpi.harness import validate
    from mpsmpi.scene import load_scene

    (case,) = validate.CASES["receding_drop"]
    sc = load_scene(case.scene, case.overrides)
    assert sc.wetting.contact_angle == 120.0
    monkeypatch.setattr(validate, "run_info", lambda p: {"l0": 5e-5, "particles": 1, "ranks": 1, "steps": 1,
                                                         "wall_s": 1.0})
    for left, passed in ((0, True), (4, False)):
        monkeypatch.setattr(ca, "measure_contact_angle", lambda sc, path: {
            "angle": 121.0, "angle_error": 1.0, "angle_apex": 120.0, "angle_late_mean": 121.5, "angle_late_min": 121.0,
            "angle_late_max": 122.0, "angle_all_points": 121.0, "angle_circle_lower": 121.0, "n_left_out": left,
            "centroid_height_late_range": 0.0, "wetted_length": 28.0 * 5e-5, "wetted_length_cap": 28.3 * 5e-5})
        recs = case.measure(case.name, sc, tmp_path / "r.h5")
        left_rec = [r for r in recs if r["quantity"].startswith("particles left on the wall")]
        assert left_rec[0]["measured"] == left and left_rec[0]["passed"] is passed
        assert all(r["passed"] for r in recs if r["target"] is not None and r is not left_rec[0])


def test_the_cap_width_is_read_at_the_first_layers_height():
    """The foot record compares the first layer (centres ~l0/2 above the wall) with the cap at that height:
    an obtuse cap overhangs its foot (wider there), an acute one narrows (by about 2 h / tan(theta))."""
    import math

    from analysis.contact_angle import young_laplace_profile_2d
    from analysis.contact_angles import _width_at

    area, h = 0.5 * math.pi * 1e-6, 2.5e-5
    for theta in (30.0, 90.0, 150.0):
        x, y = young_laplace_profile_2d(theta, area, 0.0728, 1000.0, 9.81)
        foot = x[-1] - x[0]
        assert _width_at(x, y, 0.0) == pytest.approx(foot)
        expected = foot - 2.0 * h / math.tan(math.radians(theta))
        assert _width_at(x, y, h) == pytest.approx(expected, abs=0.3 * h)   # the profile curves over h
        assert (_width_at(x, y, h) - foot) * (90.0 - theta) <= 0.0
