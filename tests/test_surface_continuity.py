"""Continuity of the CSF Laplace pressure across a surface-flag flip (``surface_tension.surface_fade``).

The free-surface flag n_i < beta n0 switches a particle into the curvature
fit's point set at once; with binary points the fitted (and smoothed)
curvature of its neighbours jumps by a fraction of 1/R when it flips
(docs/journal/stability.md section 5). With ``surface_fade`` the points are weighted
by clip((beta - n_i/n0)/fade, 0, 1), which is 0 at the threshold.
Measured numbers are printed (run with ``-s``).
"""
import numpy as np
import pytest

from mpsmpi import lattice_sums as ls
from mpsmpi.free_surface import free_surface
from mpsmpi.kernels.curvature_fit import (colour_normal, fitted_curvature_points, spread_from_points,
                                          spread_keeping, spread_weights, spread_with_weights,
                                          surface_fade_weight, weightless_rows)
from mpsmpi.kernels.neighbours import build_neighbour_list
from mpsmpi.kernels.operators import lattice_constants, number_density
from mpsmpi.scene import SceneError, load_scene

BETA = 0.97
R = 20.0                                  # drop radius / l0 (unit lattice)
ALL = np.array([True, True, True])
FLUID = np.array([True, False, False])
N0 = lattice_constants(2, 2.1)[0]


def disc():
    g = ls.lattice_offsets(2, int(R) + 3).astype(float)
    return g[np.linalg.norm(g, axis=1) <= R]


def curvature(p, fade, smoothing=4):
    """(kappa R, flags) of a unit-lattice drop, by the path of the CSF effect (``surface_tension.curvature``)
    (colour normal, fit, smoothing over the surface, fit_radius 4, re_st 3.1)."""
    n = len(p)
    kind = np.zeros(n, np.int64)
    own = np.arange(n)
    pp, ip = build_neighbour_list(p, own, n, 2.1 * (1 + 1e-9))
    pnd = np.zeros(n)
    number_density(p, kind, pp, ip, 2.1, ALL, pnd)
    surf = free_surface(pnd, N0, BETA)
    ptr, idx = build_neighbour_list(p, own, n, 4.0 * (1 + 1e-9))
    normal = np.zeros((n, 2))
    colour_normal(p, kind, ptr, idx, 3.1, FLUID, surf, normal)
    pts = surf
    if fade > 0:
        pts = np.zeros(n)
        surface_fade_weight(pnd, N0, BETA, fade, surf, pts)
    k = np.zeros(n)
    nfit = np.zeros((n, 2))
    fitted_curvature_points(p, ptr, idx, normal, surf, pts, 4.0, 2.0, np.zeros((n, 0, 2)), np.zeros(n, np.int64),
                            k, nfit)
    for _ in range(smoothing):
        ks = np.zeros(n)
        spread_from_points(p, ptr, idx, k, surf, pts, 3.1, ks)
        k = np.where(surf, ks, 0.0)
    return k * R, surf


def test_fade_weight_is_zero_at_the_flag_threshold_and_one_below_it():
    pnd = np.array([0.97, 0.92, 0.87, 0.5, 0.99, 0.5]) * N0
    surf = np.array([True, True, True, True, False, False])
    w = np.zeros(6)
    surface_fade_weight(pnd, N0, BETA, 0.1, surf, w)
    assert w == pytest.approx([0.0, 0.5, 1.0, 1.0, 0.0, 0.0], abs=1e-12)


def test_mask_points_and_unit_weights_give_the_same_fit_bit_for_bit():
    # surface_fade = 0 keeps the boolean points; weights 1/0 must be the same fit
    p = disc()
    rng = np.random.default_rng(3)
    p = p + rng.normal(0.0, 0.05, p.shape)
    n = len(p)
    k_bool, surf = curvature(p, 0.0, smoothing=0)
    ptr, idx = build_neighbour_list(p, np.arange(n), n, 4.0 * (1 + 1e-9))
    normal = np.zeros((n, 2))
    colour_normal(p, np.zeros(n, np.int64), ptr, idx, 3.1, FLUID, surf, normal)
    k = np.zeros(n)
    nfit = np.zeros((n, 2))
    fitted_curvature_points(p, ptr, idx, normal, surf, surf.astype(np.float64), 4.0, 2.0, np.zeros((n, 0, 2)),
                            np.zeros(n, np.int64), k, nfit)
    assert np.array_equal(k * R, k_bool)
    a, b = np.zeros(n), np.zeros(n)
    spread_from_points(p, ptr, idx, k, surf, surf, 3.1, a)
    spread_from_points(p, ptr, idx, k, surf, surf.astype(np.float64), 3.1, b)
    assert np.array_equal(a, b)



def _faded_disc(p, seed):
    """(p, ptr, idx, surf, pts): the points ``p`` jittered by 0.05, their list within 4, the flags
    and the fade weights (0.1) of their PND."""
    n = len(p)
    p = p + np.random.default_rng(seed).normal(0.0, 0.05, p.shape)
    ptr, idx = build_neighbour_list(p, np.arange(n), n, 4.0)
    pnd = np.zeros(n)
    number_density(p, np.zeros(n, np.int64), ptr, idx, 2.1, ALL, pnd)
    surf = pnd < BETA * N0
    pts = np.zeros(n)
    surface_fade_weight(pnd, N0, BETA, 0.1, surf, pts)
    return p, ptr, idx, surf, pts


def test_passes_over_weights_taken_once_are_spread_from_points_bit_for_bit():
    """The smoothing takes the pairs' weights once for its passes (``spread_weights``):
    each pass then gives the bits of ``spread_from_points``, fade weights in (0, 1) included."""
    p, ptr, idx, surf, pts = _faded_disc(disc(), 3)
    n = len(p)
    assert 0 < ((pts > 0) & (pts < 1)).sum() < surf.sum()
    weights = spread_weights(p, ptr, idx, surf, pts, 3.1)
    k = np.random.default_rng(4).normal(1.0, 0.1, n)
    for _ in range(3):
        a, b = np.zeros(n), np.zeros(n)
        spread_from_points(p, ptr, idx, k, surf, pts, 3.1, a)
        spread_with_weights(*weights, k, surf, pts, b)
        assert np.array_equal(a.view(np.int64), b.view(np.int64)) and a.any()
        k = a


def test_one_call_passes_keep_the_bits_of_the_pass_and_its_where():
    """``WeightedPoints``' pass in one call (``spread_keeping``, its kept rows from
    ``weightless_rows``): the bits of the pass into zeros followed by np.where(keep, kappa, pass)
    with keep = the flagged rows whose mean of ones is <= 0, isolated flagged rows included."""
    # a flagged particle with no point within 3.1
    p, ptr, idx, surf, pts = _faded_disc(np.vstack([disc(), [[R + 6.0, 0.0]]]), 5)
    n = len(p)
    pts[-1] = 0.0                              # ... and carries no weight itself
    weights = spread_weights(p, ptr, idx, surf, pts, 3.1)
    near = np.zeros(n)
    spread_with_weights(*weights, np.ones(n), surf, pts, near)
    keep = surf & (near <= 0.0)
    keep2 = np.ones(n, np.bool_)
    weightless_rows(weights[0], weights[2], surf, pts, keep2)
    assert np.array_equal(keep, keep2) and keep[-1] and keep.sum() < surf.sum()
    k = np.random.default_rng(6).normal(1.0, 0.1, n)
    for _ in range(3):
        ks = np.zeros(n)
        spread_with_weights(*weights, k, surf, pts, ks)
        a = np.where(keep, k, ks)
        b = np.full(n, 7.0)
        spread_keeping(*weights, k, surf, pts, keep2, b)
        assert np.array_equal(a.view(np.int64), b.view(np.int64))
        k = a


def _sweep(fade, q, step=0.005, reach=0.4):
    """Move surface particle q towards the centre until its flag flips; return the largest change of
    the other flagged particles' kappa R at the flip step and over all other steps."""
    p0 = disc()
    u = -p0[q] / np.linalg.norm(p0[q])
    prev = None
    at_flip, elsewhere = [], []
    for s in np.arange(0.0, reach, step):
        p = p0.copy()
        p[q] += s * u
        k, surf = curvature(p, fade)
        if prev is not None:
            keep = surf & prev[1]
            keep[q] = False
            dk = np.abs(k - prev[0])[keep].max()
            (at_flip if surf[q] != prev[1][q] else elsewhere).append(dk)
        prev = (k, surf)
    assert len(at_flip) == 1, "the sweep must cross the flag threshold once"
    return at_flip[0], max(elsewhere)


def test_flag_flip_does_not_jump_the_neighbours_curvature_with_fade():
    # the flagged particle of the R = 20 disc with the highest PND (0.918 n0), moved inwards: it
    # leaves the surface set after 0.175 l0
    k0, surf = curvature(disc(), 0.0)
    p0 = disc()
    pnd = np.zeros(len(p0))
    pp, ip = build_neighbour_list(p0, np.arange(len(p0)), len(p0), 2.1 * (1 + 1e-9))
    number_density(p0, np.zeros(len(p0), np.int64), pp, ip, 2.1, ALL, pnd)
    q = int(np.flatnonzero(surf)[np.argmax(pnd[surf])])
    jump_bin, smooth_bin = _sweep(0.0, q)
    jump_fade, smooth_fade = _sweep(0.1, q)
    print(f"\nflag flip, max |d(kappa R)| of the other surface particles: binary {jump_bin:.4f} "
          f"(other 0.005 l0 steps {smooth_bin:.5f}); fade 0.1 {jump_fade:.5f} (other steps {smooth_fade:.5f})")
    # binary points: a jump of a tenth of 1/R in one 0.005 l0 step, 20x any continuous step
    assert jump_bin > 0.1 and jump_bin > 20 * smooth_bin
    # faded points: the flip step moves kappa no more than the steps around it
    assert jump_fade < 2 * smooth_fade and jump_fade < 0.02


@pytest.mark.parametrize("over, reason", [
    ({"surface_tension.surface_fade": -0.1}, "must be >= 0"),
    ({"surface_tension.surface_fade": 2.0}, "must be <= 1"),
    ({"surface_tension.surface_fade": 0.1, "surface_tension.fit_points": "outer"}, "fit_points = 'all'"),
    ({"surface_tension.surface_fade": 0.1, "surface_tension.curvature": "count"}, "curvature = 'fit'"),
    ({"surface_tension.surface_fade": 0.1, "surface_tension.model": "potential"}, "model = 'csf'"),
])
def test_bad_surface_fade_names_file_and_key(over, reason):
    path = "jobs/droplet_oscillation.toml"
    with pytest.raises(SceneError) as e:
        load_scene(path, over)
    msg = str(e.value)
    assert msg.startswith(path) and ": surface_tension.surface_fade:" in msg and reason in msg, msg


def test_the_fade_is_a_2d_default_only():
    """2D CSF scenes fade their fit points unless told; 3D ones keep the binary
    points (with the fade the 3D sessile drop at theta0 = 120 overshot to 141
    deg and sank to 85 by 20 ms; binary 117.1: docs/journal/3d.md), and a scene's own
    value wins in either dimension."""
    from mpsmpi.effects.surface_tension import SURFACE_FADE_DEFAULT

    assert load_scene("jobs/droplet_oscillation.toml").surface_tension.surface_fade == SURFACE_FADE_DEFAULT
    assert load_scene("jobs/3d/sessile_drop.toml").surface_tension.surface_fade == 0.0
    assert load_scene("jobs/3d/droplet_oscillation.toml").surface_tension.surface_fade == 0.0
    assert load_scene("jobs/3d/sessile_drop.toml",
                      {"surface_tension.surface_fade": 0.1}).surface_tension.surface_fade == 0.1
    assert load_scene("jobs/droplet_oscillation.toml",
                      {"surface_tension.surface_fade": 0.0}).surface_tension.surface_fade == 0.0


def test_twicing_is_the_3d_default_without_wetting_only():
    """The CSF smoothing filter unless told: twicing for 3D scenes without
    [wetting] (the R/l0 = 10 free drop's period +2.9 % against +9.6 % under
    the plain average), the average in 2D and wherever a contact line is
    modelled (the 3D 120 deg sessile drop spreads to 77 deg under twicing;
    docs/journal/3d.md, "Twicing"); a scene's own value wins."""
    assert load_scene("jobs/3d/droplet_oscillation.toml").surface_tension.smoothing_filter == "twicing"
    assert load_scene("jobs/3d/laplace_sphere.toml").surface_tension.smoothing_filter == "twicing"
    assert load_scene("jobs/3d/sessile_drop.toml").surface_tension.smoothing_filter == "average"
    assert load_scene("jobs/droplet_oscillation.toml").surface_tension.smoothing_filter == "average"
    assert load_scene("jobs/wetting_spread.toml").surface_tension.smoothing_filter == "average"
    assert load_scene("jobs/3d/droplet_oscillation.toml",
                      {"surface_tension.smoothing_filter": "average"}).surface_tension.smoothing_filter == "average"
    assert load_scene("jobs/3d/sessile_drop.toml",
                      {"surface_tension.smoothing_filter": "twicing"}).surface_tension.smoothing_filter == "twicing"


@pytest.mark.mpi(min_size=2)
@pytest.mark.slow
def test_faded_csf_drop_agrees_between_1_and_2_ranks():
    # the point weights and the weighted smoothing need their halo values
    from helpers import compare_rank_counts

    sc = load_scene("jobs/droplet_oscillation.toml", {"l0": 1.0e-4, "surface_tension.surface_fade": 0.1})
    par, ser = compare_rank_counts(sc, 10)
    assert par.diag["surface_energy"] == pytest.approx(ser.diag["surface_energy"], rel=1e-9)


def _force_coupled_drop():
    # the force coupling computes its curvature in accelerate(), before the PPE has a PND
    # at r*: the fade weights must read the PND at r^n its flags came from
    sc = load_scene("jobs/droplet_oscillation.toml", {"l0": 1.0e-4, "surface_tension.coupling": "force"})
    assert sc.surface_tension.surface_fade > 0
    return sc


def test_faded_force_coupled_csf_drop_runs():
    from mpsmpi.stepper import Simulation

    sim = Simulation(_force_coupled_drop())
    for _ in range(5):
        sim.step()
    v = sim.parts.vel[sim.parts.kind == 0]
    assert np.isfinite(v).all() and np.abs(v).max() > 0


@pytest.mark.mpi(min_size=2)
def test_faded_force_coupled_csf_drop_agrees_between_1_and_2_ranks():
    from helpers import compare_rank_counts

    compare_rank_counts(_force_coupled_drop(), 5)
