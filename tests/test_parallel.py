"""MPI: slabs, migration, halo and 1-vs-2-rank agreement (run under mpirun -n 2).

Agreement tolerance: neighbour lists come in an order that does not depend on
the partition (cells of a global grid, global id within a cell), so the
only rank-count dependence is the pressure solve (BoomerAMG differs with the
partition; CG stops at rtol = 1e-8). Over the steps below that gives
position differences ~1e-9 l0; we require < 1e-6 l0 and pressure within
1e-5 of its maximum.
"""
import numpy as np
import pytest
from mpi4py import MPI

from helpers import compare_rank_counts, scene_dict
from mpsmpi.parallel.halo import HaloPlan, migrate
from mpsmpi.parallel.slabs import Slabs, owner_of
from mpsmpi.particles import Particles
from mpsmpi.scene import load_scene, parse_scene

comm = MPI.COMM_WORLD


def _random_particles(n_total, seed):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 1, (n_total, 2))
    gid = np.arange(n_total, dtype=np.int64)
    mine = gid % comm.size == comm.rank
    return Particles(pos[mine], rng.normal(size=(n_total, 2))[mine], np.zeros(mine.sum()),
                     np.zeros(mine.sum(), np.int8), gid[mine], np.zeros((mine.sum(), 2))), pos


@pytest.mark.mpi(min_size=2)
def test_migration_loses_and_duplicates_nothing():
    parts, _ = _random_particles(5000, 3)
    slabs = Slabs(comm, (0.0, 1.0))
    slabs.rebalance(parts.pos, None)
    for k in range(3):
        parts = migrate(comm, parts, slabs)
        assert np.all(owner_of(slabs.edges, parts.pos[:, 0]) == comm.rank)
        parts.pos[:, 0] = (parts.pos[:, 0] + 0.17) % 1.0
    ids = np.concatenate(comm.allgather(parts.gid))
    assert len(ids) == 5000 and len(np.unique(ids)) == 5000
    counts = comm.allgather(parts.n)
    assert max(counts) - min(counts) < 0.2 * 5000 / comm.size + 50


@pytest.mark.mpi(min_size=2)
def test_halo_holds_exactly_the_particles_near_the_slab():
    parts, allpos = _random_particles(4000, 5)
    slabs = Slabs(comm, (0.0, 1.0))
    slabs.rebalance(parts.pos, None)
    parts = migrate(comm, parts, slabs)
    width = 0.05
    plan = HaloPlan(comm, slabs, parts.pos, width)
    halo = plan.gather(parts)
    lo, hi = slabs.edges[comm.rank], slabs.edges[comm.rank + 1]
    x = allpos[:, 0]
    expect = np.nonzero(((x >= lo - width) & (x < lo)) | ((x >= hi) & (x < hi + width)))[0]
    assert sorted(halo.gid.tolist()) == sorted(expect.tolist())
    # a field refresh through the same plan returns the owners' values
    (vals,) = plan.update(parts.gid.astype(float) * 2.0)
    assert np.array_equal(vals, halo.gid * 2.0)


@pytest.mark.mpi(min_size=2)
@pytest.mark.slow
def test_dam_break_agrees_between_1_and_2_ranks():
    sc = load_scene("jobs/dam_break.toml", {"l0": 0.008, "parallel.rebalance_every": 10})
    par, _ = compare_rank_counts(sc, 60)
    assert par.step_no == 60


@pytest.mark.mpi(min_size=2)
@pytest.mark.slow
def test_hydrostatic_agrees_between_1_and_2_ranks():
    sc = load_scene("jobs/hydrostatic.toml", {"l0": 0.01, "parallel.rebalance_every": 7})
    compare_rank_counts(sc, 40)


@pytest.mark.mpi(min_size=2)
@pytest.mark.slow
@pytest.mark.parametrize("scene", ["jobs/3d/droplet_mode2.toml", "jobs/droplet_mode2.toml"])
def test_the_drop_with_the_height_fit_s_own_list_agrees_between_1_and_2_ranks(scene):
    """The height fit reads its points on its own list (StepState.surface_list) while the main
    list stops at re_st + l0 + skin: the halo must still carry the flagged particles within the
    fit's reach h of a slab's edge (its width stays h + skin), else the curvature of the
    particles near the edge, and with it the surface pressures, differ from one rank's (the 2D
    drop also reads the interface depth on its strained layer, ``interface_depth_within``)."""
    sc = load_scene(scene)
    par, ser = compare_rank_counts(sc, 4)
    eff = next(e for e in par.effects if e.name == "surface_tension")
    assert par.r_halo == pytest.approx(eff.surface_radius + par.ctx.skin) and par.r_list < 0.75 * par.r_halo
    assert par.diag["n_surface"] == ser.diag["n_surface"] > 0



@pytest.mark.mpi(min_size=2)
@pytest.mark.slow
def test_the_kept_neighbour_list_agrees_between_1_and_2_ranks():
    """``[kernel] keep_skin``: between builds every rank keeps its particles, their order and
    its halo plan; the build is a collective decision on the largest move, so both runs
    rebuild at the same steps and their sums keep the rank-independent (cell, gid) order."""
    sc = load_scene("jobs/droplet_oscillation.toml", {"kernel.keep_skin": 0.3})
    par, ser = compare_rank_counts(sc, 40)
    assert par.list_builds == ser.list_builds and 1 < par.list_builds < 40


@pytest.mark.mpi(min_size=2)
@pytest.mark.slow
@pytest.mark.parametrize("depth", ["fit", "fit_tops", "area_radius"])
def test_the_interface_depth_read_off_the_fit_agrees_between_1_and_2_ranks(depth):
    """``interface_depth = "fit_tops"`` averages the column tops' offset over every rank and
    ``"area_radius"`` the fitted curve's mean radius about the centroid (``reducer.sum``),
    ``"fit"`` reads the fit's own offset: a drop split across slabs must take the same depths,
    so the same pressures, as on one rank."""
    sc = load_scene("jobs/droplet_mode2.toml", {"l0": 1.0e-4, "surface_tension.interface_depth": depth})
    par, ser = compare_rank_counts(sc, 4)
    assert par.diag["n_surface"] == ser.diag["n_surface"] > 0

def _sessile_drop_beside_a_bare_floor():
    """A CSF sessile drop (pressure coupling, wetting) at x in [-1, 1] mm on a
    floor that runs on to x = -4 mm: a slab left of x = -1.5 mm holds wall
    particles only, so none of its particles carries a surface pressure."""
    data = {
        "name": "bare_floor", "dim": 2, "l0": 1.0e-4,
        "domain": {"lo": [-4.5e-3, -0.6e-3], "hi": [2.5e-3, 2.0e-3]},
        "time": {"t_end": 1.0, "dt_max": 1.0e-5},
        "gravity": {"g": [0.0, -9.81]},
        "viscosity": {"nu": 1.0e-4},
        "surface_tension": {"model": "csf", "sigma": 0.0728},
        "wetting": {"contact_angle": 60.0},
        "pressure": {"source": "pnd", "relaxation": 0.2, "rtol": 1.0e-10},
        "parallel": {"rebalance_every": 0},
        "fluid": [{"shape": "circle", "center": [0.0, 0.0], "radius": 1.0e-3, "clip_lo": [-1.0e-3, 0.0]}],
        "wall": [{"shape": "floor", "lo": [-4.0e-3, 0.0], "hi": [2.0e-3, 1.5e-3]}],
    }
    return parse_scene(data)


def _slab_of_bare_floor(sim, layout):
    """Rank 0 owns x < -1.5 mm (floor only); the other ranks split the drop's
    span evenly. The first step migrates every particle to these slabs."""
    if sim.size == 1:
        return
    inner = np.linspace(-1.2e-3, 1.2e-3, sim.size)[1:-1]
    sim.decomposition.edges = np.concatenate([[-np.inf, -1.5e-3], inner, [np.inf]])


@pytest.mark.mpi(min_size=3)
def test_a_slab_without_surface_fluid_takes_the_same_collective_steps():
    """Surface pressures set on some ranks only: every rank takes the same
    halo exchanges (the choice is reduced over the ranks) and the run agrees
    with one rank. A per-rank choice hung here at 3 ranks (the bare-floor
    rank skipped the Dirichlet right-hand side's halo refresh)."""
    sc = _sessile_drop_beside_a_bare_floor()
    par, ser = compare_rank_counts(sc, 6, prepare=_slab_of_bare_floor)
    own_fluid = int((par.parts.kind == 0).sum())
    on_bare = comm.allgather((par.rank, own_fluid, par.parts.n))
    assert on_bare[0][1] == 0 and on_bare[0][2] > 0        # rank 0: wall particles, no fluid
    assert all(f > 0 for r, f, _ in on_bare[1:])           # every other rank holds part of the drop
    assert par.diag["surface_energy"] > 0 and par.diag["surface_energy"] == pytest.approx(
        ser.diag["surface_energy"], rel=1e-6)


@pytest.mark.mpi(min_size=2)
def test_the_reducer_gives_every_rank_the_same_decision():
    from mpsmpi.parallel.reducer import Reducer

    red = Reducer(comm)
    last = comm.rank == comm.size - 1
    assert red.any(last) is True and red.any(False) is False    # one rank's flag decides for all
    assert red.offset(comm.rank + 1) == comm.rank * (comm.rank + 1) // 2
    assert red.sum(comm.rank) == comm.size * (comm.size - 1) // 2 and red.max(comm.rank) == comm.size - 1
    a = np.array([1.0, float(comm.rank)])
    assert red.sum_into(a) is a and a.tolist() == [comm.size, comm.size * (comm.size - 1) / 2]
    b = np.array([float(comm.rank), -float(comm.rank)])
    assert red.max_into(b).tolist() == [comm.size - 1, 0.0]
    assert red.gather(comm.rank) == list(range(comm.size))
