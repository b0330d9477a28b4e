"""The MPH pressure (``[pressure] model = "mph"``, mpsmpi/pressure_mph.py): fast checks.

A free square of fluid (no gravity, no walls) whose lattice is compressed or
expanded before the first step: at rest, the pressure is kappa psi^+ balanced
by the implicit terms, so a compressed block carries P > 0 and an expanded
one P = 0 exactly. The system is symmetric positive definite, the pressure's
forces conserve momentum, and 1 and 2 ranks agree.
"""
import numpy as np
import pytest
from mpi4py import MPI

from helpers import compare_rank_counts, kept_system
from mpsmpi.kernels import FLUID
from mpsmpi.pressure_mph import RADIUS, pressure_norms
from mpsmpi.scene import parse_scene
from mpsmpi.stepper import Simulation

KAPPA = 1.0e5      # Pa
LAMBDA = 1.0e-3    # Pa s


def block_scene(**pressure):
    p = {"model": "mph", "bulk_modulus": KAPPA, "bulk_viscosity": LAMBDA, "rtol": 1e-12}
    p.update(pressure)
    return parse_scene({
        "name": "mph_block", "dim": 2, "l0": 1.0e-3,
        "domain": {"lo": [-0.03, -0.03], "hi": [0.03, 0.03]},
        "time": {"t_end": 1.0, "dt_max": 1.0e-4},
        "pressure": p,
        "parallel": {"rebalance_every": 0},
        "fluid": [{"shape": "rectangle", "lo": [-0.008, -0.008], "hi": [0.008, 0.008]}],
    })


def strained_block(factor, comm=MPI.COMM_SELF):
    sim = Simulation(block_scene(), comm)
    sim.parts.pos[:] *= factor
    return sim


def test_norms_make_psi_the_volumetric_compression():
    """A uniform dilation x -> (1 + eps) x changes psi by -d eps (first order), A1."""
    from mpsmpi.lattice_sums import lattice_offsets

    for d in (2, 3):
        n0, norm = pressure_norms(d)
        off = lattice_offsets(d, 3)
        r = np.sqrt((off ** 2).sum(axis=1))
        r = r[r > 0]
        eps = 1e-6
        rs = r * (1 + eps)
        n = (np.where(rs < RADIUS, 1 - rs / RADIUS, 0.0) ** 2).sum()
        assert (n - n0) / norm == pytest.approx(-d * eps, rel=1e-4)


def test_a_compressed_block_pushes_and_an_expanded_one_does_not():
    sim = strained_block(0.99)
    sim.step()
    p = sim.parts
    core = (np.abs(p.pos) < 0.004).all(axis=1)
    # psi ~ 2 x 1 % compression: P of order kappa 0.02 = 2 kPa in the core
    assert p.pressure[core].min() > 0.2 * KAPPA * 0.02
    assert np.isfinite(p.pressure).all()
    sim.ppe.destroy()

    sim = strained_block(1.01)
    sim.step()
    assert np.abs(sim.parts.pressure).max() == 0.0
    assert np.abs(sim.parts.vel).max() == 0.0
    sim.ppe.destroy()


def test_the_system_is_symmetric_positive_definite_and_conserves_momentum():
    sim = strained_block(0.99)
    rng = np.random.default_rng(3)
    sim.parts.pos[:] += rng.uniform(-0.1, 0.1, sim.parts.pos.shape) * sim.scene.l0
    sim.parts.vel[:] = rng.uniform(-0.01, 0.01, sim.parts.vel.shape)
    sim.ppe.keep_system = True
    m0 = sim.parts.vel[sim.parts.kind == FLUID].sum(axis=0)
    sim.step()
    A = kept_system(sim)
    assert np.abs(A - A.T).max() <= 1e-12 * np.abs(A).max()
    assert np.linalg.eigvalsh(0.5 * (A + A.T)).min() > 0.0
    # no walls, no other effect: the pressure's pair forces cancel, the momentum stays
    m1 = sim.parts.vel[sim.parts.kind == FLUID].sum(axis=0)
    scale = np.abs(sim.parts.vel).sum()
    assert np.abs(m1 - m0).max() < 1e-12 * scale
    assert scale > 0.0
    sim.ppe.destroy()


def test_mph_keys_need_their_model():
    from mpsmpi.params import SceneError

    with pytest.raises(SceneError, match="bulk_modulus"):
        block_scene(bulk_modulus=0.0)
    with pytest.raises(SceneError, match="applies to model = 'mph' only"):
        block_scene(model="mps")


@pytest.mark.mpi(min_size=2)
def test_mph_agrees_between_1_and_2_ranks():
    def prepare(sim, layout):
        sim.parts.pos[:] *= 0.99
        # a velocity field that is the same function of the particle on every rank
        sim.parts.vel[:, 0] = 0.01 * np.sin(sim.parts.gid * 0.7)
        sim.parts.vel[:, 1] = 0.01 * np.cos(sim.parts.gid * 1.3)

    compare_rank_counts(block_scene(), 8, prepare)


def test_the_virial_pressure_of_a_uniform_pressure_is_that_pressure_on_the_lattice():
    """A1: with N_p = sum(-w_p' r)/d the pair forces of a uniform P carry the stress P (interior of a lattice)."""
    from analysis.mph import virial_pressure
    from helpers import square_lattice

    for d in (2, 3):
        x = square_lattice(9, 1.0e-3, d)
        p = virial_pressure(x, np.full(len(x), 250.0), 1.0e-3, d)
        interior = (np.abs(x) < 2.5e-3).all(axis=1)
        assert p[interior] == pytest.approx(250.0, rel=1e-12)


def test_mph_refuses_an_effect_that_sets_surface_pressures_and_drops_the_attraction_core():
    from mpsmpi.scene import load_scene

    with pytest.raises(ValueError, match="sets surface pressures"):
        Simulation(load_scene("jobs/square_droplet.toml", {"pressure.model": "mph", "pressure.bulk_modulus": KAPPA,
                                                          "pressure.bulk_viscosity": LAMBDA}), MPI.COMM_SELF)
    over = {"surface_tension.model": "attraction"}
    mps = Simulation(load_scene("jobs/square_droplet.toml", over), MPI.COMM_SELF)
    mph = Simulation(load_scene("jobs/square_droplet.toml", dict(over, **{
        "pressure.model": "mph", "pressure.bulk_modulus": KAPPA, "pressure.bulk_viscosity": LAMBDA})), MPI.COMM_SELF)
    (a_mps,), (a_mph,) = ([e for e in s.effects if e.name == "surface_tension"] for s in (mps, mph))
    assert a_mps.Ac > 0 and a_mph.Ac == 0.0
    assert a_mph.dt_limit(mph) > a_mps.dt_limit(mps)
    for s in (mps, mph):
        s.ppe.destroy()


@pytest.mark.mpi(min_size=2)
def test_difference_attraction_agrees_between_1_and_2_ranks():
    """The attraction's difference form (two halo messages: D, then Phi^+) with the MPH pressure on a
    square drop across the slab edge: 1 and 2 ranks agree after 8 steps."""
    sc = parse_scene({
        "name": "mph_diff", "dim": 2, "l0": 5.0e-5,
        "domain": {"lo": [-1.5e-3, -1.5e-3], "hi": [1.5e-3, 1.5e-3]},
        "time": {"t_end": 1.0, "dt_max": 1.0e-5},
        "surface_tension": {"model": "attraction", "gradient": "difference", "sigma": 0.0728},
        "pressure": {"model": "mph", "bulk_modulus": 2.0e4, "bulk_viscosity": 1.0e-3, "rtol": 1e-12},
        "parallel": {"rebalance_every": 0},
        "fluid": [{"shape": "rectangle", "lo": [-4.0e-4, -4.0e-4], "hi": [4.0e-4, 4.0e-4]}],
    })
    compare_rank_counts(sc, 8)


@pytest.mark.parametrize("d", [2, 3])
def test_the_rows_on_the_short_list_are_those_on_the_long_list(d):
    """The assembly walks the short list (re_pnd + skin at r^n) instead of one reaching an effect's
    radius + skin: at r* (each particle moved by < skin/2) its densities, rows and rates are the
    same bits, since every pair within h_p at r* lies within re_pnd + skin at r^n (h_p <= re_pnd)
    and the sub-list keeps the list's order."""
    from mpsmpi.kernels.mph import density_rows, rate_rows
    from mpsmpi.kernels.neighbours import build_neighbour_list

    rng = np.random.default_rng(3)
    l0, re_pnd, skin = 1.0, 2.1, 0.6
    lat = np.stack(np.meshgrid(*[np.arange(9.0)] * d, indexing="ij"), -1).reshape(-1, d)
    pos_n = lat + 0.1 * rng.standard_normal(lat.shape)
    n = len(pos_n)
    ptr, idx, ptr_s, idx_s = build_neighbour_list(pos_n, np.arange(n), n, (3.5 + skin) * l0, (re_pnd + skin) * l0)
    assert len(idx_s) < 0.6 * len(idx)
    step = rng.standard_normal(pos_n.shape)
    pos = pos_n + 0.49 * skin * step / np.linalg.norm(step, axis=1, keepdims=True)
    vel = rng.standard_normal(pos.shape)
    rows = np.arange(0, n, 2)
    col_base = np.where(np.arange(n) % 3 == 0, -1, d * np.arange(n))   # a third of them not unknowns
    extra = d * n + np.arange(len(rows))
    h = RADIUS * l0
    assert h <= re_pnd
    out = []
    for p, i in ((ptr, idx), (ptr_s, idx_s)):
        dens, counts, _ = density_rows(pos, p, i, h, rows, col_base, extra)
        out.append((dens, counts) + rate_rows(pos, vel, p, i, h, 1.3, 0.5, rows, col_base, extra,
                                              np.ones(len(rows)), counts))
    for a, b in zip(*out):
        assert np.array_equal(a, b)
