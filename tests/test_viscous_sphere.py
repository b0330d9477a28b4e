"""The exact linear mode of a free viscous sphere (analysis.viscous_sphere) and the 3D
issue-24 records read against it (mpsmpi.harness.drops, 3D branch). Fast: no run."""
import cmath
import math

import numpy as np
import pytest

from analysis.oscillation import damped_period, lamb_period_3d, viscous_damping_3d
from analysis.viscous_sphere import bessel_ratio, viscous_sphere_mode
from mpsmpi.harness import drops
from mpsmpi.scene import load_scene

SIGMA, RHO, R = 0.0728, 1000.0, 1e-3


@pytest.mark.parametrize("x", [0.3 + 0.1j, 3.0 + 2.0j, 20.0 - 15.0j, 60.0 + 60.0j])
def test_bessel_ratio_is_the_closed_form_of_i2_over_i1(x):
    # i_1 = (x cosh x - sinh x)/x^2, i_2 = ((x^2 + 3) sinh x - 3 x cosh x)/x^3; the ratio through tanh
    # (no overflow at |x| = 85)
    t = cmath.tanh(x)
    exact = ((x * x + 3) * t - 3 * x) / (x * (x - t))
    assert bessel_ratio(1, x) == pytest.approx(exact, rel=1e-10)


@pytest.mark.parametrize("mode", [2, 3])
def test_exact_viscous_sphere_mode_tends_to_lamb_with_a_square_root_correction(mode):
    deficits = []
    for nu in (1e-8, 1e-7, 1e-6):
        gamma, T = viscous_sphere_mode(SIGMA, RHO, R, nu, mode)
        lamb = damped_period(lamb_period_3d(SIGMA, RHO, R, mode), viscous_damping_3d(nu, R, mode))
        # the period tends to Lamb's (with its damping correction) as nu^(3/2) (measured: 1.9e-4 / 3.7e-4 at
        # nu = 1e-6 for mode 2 / 3), the damping to (n-1)(2n+1) nu / R^2
        assert 0 < T / lamb - 1 < 1e-3 * (nu / 1e-6) ** 1.4
        deficits.append(1 - gamma / viscous_damping_3d(nu, R, mode))
    assert 0 < deficits[0] < deficits[1] < deficits[2] < 0.05
    # the boundary layer's correction: relative order (nu / (omega R^2))^(1/2), a factor 10^(1/2) per decade
    for a, b in zip(deficits, deficits[1:]):
        assert b / a == pytest.approx(math.sqrt(10), rel=0.05)


def test_the_3d_drop_mode_at_its_ohnesorge_number():
    # jobs/3d/droplet_mode2.toml: Oh = 0.037; the exact mode is 0.47 % longer than the records' former
    # reference (Lamb with the viscous correction, 8.251 ms) and damps at 44.7 1/s against Lamb's 50
    gamma, T = viscous_sphere_mode(SIGMA, RHO, R, 1e-5, 2)
    assert T == pytest.approx(8.2897e-3, rel=2e-4) and gamma == pytest.approx(44.74, rel=2e-3)
    lamb = damped_period(lamb_period_3d(SIGMA, RHO, R, 2), 50.0)
    assert T / lamb - 1 == pytest.approx(0.0047, abs=2e-4)


def test_a_very_viscous_sphere_stops_oscillating():
    # followed from the drop's Oh upwards, the mode-2 frequency falls and vanishes near Oh = 0.77
    # (the root reaches the real axis); at Oh = 0.5 it is 0.73 of Lamb's
    start, ratios = None, {}
    for oh in (0.037, 0.2, 0.5, 0.7, 0.76, 0.78):
        nu = oh * math.sqrt(SIGMA * R / RHO)
        gamma, T = viscous_sphere_mode(SIGMA, RHO, R, nu, 2, start=start)
        ratios[oh] = lamb_period_3d(SIGMA, RHO, R, 2) / T
        start = complex(-gamma, 2 * math.pi / T) if math.isfinite(T) else None
    assert 1 > ratios[0.037] > ratios[0.2] > ratios[0.5] > ratios[0.7] > ratios[0.76] > 0
    assert ratios[0.5] == pytest.approx(0.731, abs=2e-3)
    assert ratios[0.78] == 0.0


def first_frame_3d(count):
    import xarray as xr

    pos = np.zeros((1, count, 3))
    return xr.Dataset({"position": (("time", "particle", "dim"), pos)}, coords={"time": [0.0]})


def test_3d_records_read_the_exact_mode_at_the_volume_radius(monkeypatch):
    import mpsmpi.output

    sc = load_scene("jobs/3d/droplet_mode2.toml")         # R/l0 = 10
    T_nominal, gamma = drops.drop_reference(sc)
    assert drops.period_reference_name(sc) == drops.EXACT_3D
    assert T_nominal == pytest.approx(viscous_sphere_mode(SIGMA, RHO, R, 1e-5, 2)[1], rel=1e-12)
    assert gamma == pytest.approx(50.0)                   # the damping target stays Lamb's at R
    # the lattice ball of R/l0 = 10 holds 4224 particles: R_V = 1.00279 mm
    monkeypatch.setattr(mpsmpi.output, "open_frames", lambda out, group="fluid", frames=None: first_frame_3d(4224))
    R_V = drops.volume_radius(sc, "x.h5")
    assert R_V == pytest.approx(1e-4 * (3 * 4224 / (4 * math.pi)) ** (1 / 3))
    assert R_V / R == pytest.approx(1.00279, abs=1e-5)
    T_ref, gamma_V = drops.drop_reference(sc, "x.h5")
    assert T_ref == pytest.approx(viscous_sphere_mode(SIGMA, RHO, R_V, 1e-5, 2)[1], rel=1e-12)
    assert T_ref / T_nominal == pytest.approx((R_V / R) ** 1.5, rel=2e-3) and gamma_V == gamma
    # a synthetic signal 4 % long: judged against T_ref, with Lamb's error beside it and R_V in the record
    t = np.arange(1, 1300) * 2e-5
    T = 1.04 * T_ref
    y = 1.5 * 0.025 * np.exp(-gamma * t) * np.sin(2 * math.pi * t / T)      # deformation = 3 eps / 2 in 3D
    monkeypatch.setattr(drops, "drop_signal", lambda sc, out: (t, y))
    monkeypatch.setattr(drops, "run_info", lambda out: {"l0": 1e-4, "particles": 4224, "ranks": 1, "steps": 1299,
                                                        "wall_s": 1.0})
    recs = drops.drop_records("c", sc, "x.h5", target=0.05)
    T_lamb, _ = drops.lamb_reference(sc)
    for k in (2, 3):
        (r,) = [r for r in recs if f"first {k} periods" in r["quantity"] and "period (s)" in r["quantity"]]
        assert r["reference"] == T_ref and r["error"] == pytest.approx(0.04, abs=1e-4) and r["passed"] is True
        assert r["error_vs_lamb"] == pytest.approx(T / T_lamb - 1, abs=1e-4)
        assert r["reference_name"] == drops.EXACT_3D
        assert (r["volume_radius_m"], r["nominal_radius_m"]) == (pytest.approx(R_V), 1e-3)
        assert "area_radius_m" not in r
    (amp,) = [r for r in recs if "initial relative amplitude" in r["quantity"]]
    assert amp["measured"] == pytest.approx(0.025, rel=1e-3)
    recs = drops.drop_records("c", sc, "x.h5", target=0.03)
    assert [r["passed"] for r in recs if "period (s)" in r["quantity"]] == [False, False]


def test_an_inviscid_3d_drop_keeps_lamb():
    sc = load_scene("jobs/3d/droplet_mode2.toml")
    sc = sc.replace(viscosity=None)
    assert drops.period_reference_name(sc) == drops.LAMB
    assert drops.drop_reference(sc, "never-opened.h5")[0] == pytest.approx(lamb_period_3d(SIGMA, RHO, R, 2))
