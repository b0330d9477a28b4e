"""The water drop's diagnostics (tools/water_energy.py, tools/water_probe.py) on synthetic particle sets:
each part of the energy split moves when, and only when, what it names moves."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

from water_energy import frame_parts, period_growth  # noqa: E402
from water_probe import nearest  # noqa: E402

L0 = 5.0e-5
R = 20 * L0


def disc(scale=1.0, ripple=0.0, mode=12):
    """Particles on rings of radius (k + 1/2) l0 (spacing ~ l0 along each ring: a disc of
    radius R without the lattice's staircase), positions scaled by ``scale``; the outer ring
    moved radially by ``ripple`` l0 cos(mode theta) (a particle-scale roughness)."""
    out = []
    for k in range(20):
        r = (k + 0.5) * L0
        m = max(1, round(2 * math.pi * r / L0))
        th = 2 * math.pi * (np.arange(m) + 0.5 * k) / m
        rr = r + (ripple * L0 * np.cos(mode * th) if k == 19 else 0.0)
        out.append(np.c_[rr * np.cos(th), rr * np.sin(th)])
    return scale * np.concatenate(out)


def parts(pos):
    return frame_parts(pos, np.zeros_like(pos), L0, 1000.0, 0.0728)


def test_area_drift_moves_area_not_shape():
    a, b = parts(disc()), parts(disc(1.005))
    assert b["A_2"] / a["A_2"] == pytest.approx(1.005 ** 2, rel=1e-9)
    assert b["A_c"] / a["A_c"] - 1 > 0.005          # the level line's area follows
    assert abs(b["shape"] / a["shape"] - 1) < 1e-3  # a dilation keeps the shape
    assert b["P"] / a["P"] - 1 > 0.003


def test_ripple_moves_roughness_not_area():
    a, b = parts(disc()), parts(disc(ripple=0.4, mode=12))
    assert b["rough_l0"] > 1.5 * a["rough_l0"]      # what the 2 l0 blur lets through of a 0.4 l0 ripple
    assert abs(b["A_2"] / a["A_2"] - 1) < 1e-4     # the particles' own area hardly moves
    assert abs(b["mode2"]) < 1e-3 and abs(a["mode2"]) < 1e-3


def test_mode2_amplitude_reads_an_ellipse():
    p = disc()
    eps = 0.03
    e = p * np.array([1 + eps, 1 / (1 + eps)])
    assert parts(e)["mode2"] == pytest.approx(eps, rel=0.15)


def test_period_growth_is_the_records_running_mean():
    t = np.linspace(0, 10.0, 1001)
    v = 1 + 0.1 * np.cos(2 * math.pi * t) + 1e-3 * t       # a swing and a slow drift, period 1
    first, growth, last = period_growth(t, v, 1.0, 1.0)
    assert first == pytest.approx(1 + 1e-3 * 1.5, rel=1e-3)
    assert growth == pytest.approx(1e-3 * 8 / first, rel=2e-2)
    assert last == pytest.approx(growth, rel=1e-9)
    from mpsmpi.harness.stress import energy_growth

    assert growth == pytest.approx(energy_growth(t, v, 1.0, 1.0), rel=1e-12)


def test_nearest_finds_the_pair():
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [1.2, 0.0], [5.0, 5.0]])
    d, j = nearest(pos, np.array([0, 1, 3]))
    assert d == pytest.approx([1.0, 0.2, math.hypot(3.8, 5.0)])
    assert j.tolist() == [1, 2, 2]
