"""3D validation targets in short (< 60 s) in-process versions, and the wiring
of the 3D cases into ``make validate``. The full-length runs are the
``*_3d`` cases of mpsmpi.harness.validate (mpsmpi/harness/validate3d.py); measured numbers in
docs/journal/3d.md. The CSF drop's period (within 5 % of Lamb's) is the record
droplet_oscillation_3d[model=csf] of make validate, not a CI test."""
import math

import numpy as np
import pytest
from mpi4py import MPI

from analysis.dam_break import front_series
from mpsmpi.output import open_diagnostics, open_frames
from mpsmpi.runner import run
from mpsmpi.scene import load_scene


def test_3d_cases_are_part_of_make_validate():
    from mpsmpi.harness import validate, validate3d

    for name, fn in validate3d.CASES.items():
        assert name.endswith("_3d") and validate.CASES[name] is fn
    # the 2D cases are still there, in their order, before the 3D ones
    assert list(validate.CASES)[:5] == ["hydrostatic", "dam_break", "droplet_oscillation", "square_droplet",
                                        "wetting_spread"]


def test_3d_free_drops_run_the_potential_model_with_the_2d_stabilisers():
    # as the 2D droplet and square drop do; the 3D Laplace sphere diverged at 1.19 ms without them
    from mpsmpi.harness import cases, validate3d

    pot = validate3d.free_drop_overrides("potential")
    assert pot == {"surface_tension.model": "potential", **cases.POTENTIAL_STABILISERS}
    assert validate3d.free_drop_overrides("csf") == {"surface_tension.model": "csf"}
    for over in (pot, validate3d.free_drop_overrides("csf")):
        load_scene("jobs/3d/laplace_sphere.toml", over)          # valid keys for both scenes
        load_scene("jobs/3d/droplet_oscillation.toml", over)


def test_3d_oscillation_reference_is_lamb_3d_with_the_viscous_correction():
    # the shipped 3D drop's record reads Lamb (validate3d.droplet_oscillation_3d); the issue-24 3D records
    # read the exact viscous mode (tests/test_drop_3d.py)
    from mpsmpi.harness.drops import lamb_reference as oscillation_reference

    sc = load_scene("jobs/3d/droplet_oscillation.toml")
    T, gamma = oscillation_reference(sc)
    omega0 = math.sqrt(2 * 1 * 4 * 0.0728 / (1000.0 * 1e-9))      # n (n-1)(n+2) sigma / (rho R^3)
    assert gamma == pytest.approx((2 - 1) * (2 * 2 + 1) * 1e-5 / 1e-6)   # 50 1/s
    assert T == pytest.approx(2 * math.pi / math.sqrt(omega0 ** 2 - gamma ** 2))
    assert 2 * math.pi / omega0 == pytest.approx(8.233e-3, rel=1e-3)


@pytest.mark.slow
def test_3d_laplace_jump_of_a_csf_sphere_within_5_percent(tmp_path):
    """R/l0 = 10 sphere at rest, 1 ms (50 steps): the pressure inside r < R/2 vs
    2 sigma / R (the validate case over 1-3 ms, 2 ranks: 148.6 Pa, +2.1 % with the 3D
    default twicing, 142.4 Pa with the plain average; this 1 ms reads 142.1 Pa)."""
    from mpsmpi.harness.validate3d import laplace_jump

    sc = load_scene("jobs/3d/laplace_sphere.toml", {"time.t_end": 1.0e-3, "output.every": 2.5e-4})
    _, path = run(sc, tmp_path / "lap.h5", MPI.COMM_SELF, progress=False)
    fr = open_frames(path)
    R, sigma = 1e-3, 0.0728
    p = np.mean([laplace_jump(fr.position.values[k], fr.pressure.values[k], R) for k in (-2, -1)])
    ref = 2 * sigma / R
    print(f"\n3D CSF Laplace jump {p:.1f} Pa vs 2 sigma/R = {ref:.1f} Pa ({(p - ref) / ref:+.2%})")
    assert abs(p - ref) / ref < 0.05
    d = open_diagnostics(path)
    assert float(d.max_speed.max()) < 0.05           # m/s: the sphere stays at rest


def _sliding_block_frames(series, lead, late_scale=1.0, l0=0.01):
    """Frames of a 3D block (4 x 5 x 3 particles, spacing l0) whose front follows the
    Martin & Moyce ``series`` (a = 0.1 m) ``lead`` earlier in T, its Z - Z(1.5) scaled by
    ``late_scale`` after T = 1.5; a drop thrown far ahead (not the surge front)."""
    from types import SimpleNamespace

    from analysis.dam_break import load_martin_moyce

    T_ref, Z_ref = load_martin_moyce()[series]
    T = np.linspace(0.0, 3.4, 120)
    Z = np.interp(T + lead, np.r_[0.0, T_ref], np.r_[1.0, Z_ref])
    z15 = np.interp(1.5 + lead, np.r_[0.0, T_ref], np.r_[1.0, Z_ref])
    Z = np.where(T + lead > 1.5, z15 + late_scale * (Z - z15), Z)
    g = np.stack(np.meshgrid(np.arange(4), np.arange(5), np.arange(3), indexing="ij"), -1).reshape(-1, 3) * l0
    pos = []
    for z in Z:
        block = g + np.array([0.1 * z - 0.5 * l0 - 3 * l0, 0.0, 0.0])
        pos.append(np.vstack([block, [[0.1 * z + 0.05, 0.0, 0.0]]]))
    t = T / math.sqrt(2 * 9.81 / 0.1)
    return SimpleNamespace(time=SimpleNamespace(values=t), position=SimpleNamespace(values=np.array(pos))), l0


@pytest.mark.parametrize("late_scale, passes", [(1.0, True), (0.8, False)])
def test_3d_dam_break_records_read_the_body_front_on_martin_moyces_clock(late_scale, passes):
    """The dam_break_3d records (analysis.dam_break.martin_moyce_records on the frames' body
    front along x): a 3D front of the table's shape released 0.25 earlier in T passes on
    M&M's clock whatever the drop ahead of it; 20 % slower after T = 1.5, it misses."""
    from analysis.dam_break import martin_moyce_records
    from mpsmpi.harness.validate import record

    frames, l0 = _sliding_block_frames("a_2.25in", 0.25, late_scale)
    t, front = front_series(frames, l0)
    recs = [r for r in martin_moyce_records("dam_break_3d", t, front, 0.1, 9.81, 0.0, record, {})
            if r["case"] == "dam_break_3d[series=a_2.25in]" and r["target"] is not None]
    assert len(recs) == 2 and all(r["passed"] is passes for r in recs)
    assert recs[0]["shift"] == pytest.approx(0.25, abs=0.02)
