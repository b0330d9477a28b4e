"""``[wetting] line_particle`` (issue 26): the contact line's outermost first-layer
particle kept in the Dirichlet set and the Young band whatever its own n."""
import math

import numpy as np
import pytest

from mpsmpi.kernels.curvature_fit import local_contact_angle
from mpsmpi.kernels.line_particle import line_particles
from mpsmpi.kernels.operators import number_density
from mpsmpi.scene import parse_scene
from tests.helpers import assert_refused, brute_force_lists, scene_dict

WET = {"surface_tension.sigma": 0.0728, "surface_tension.smoothing_filter": "average", "wetting.contact_angle": 60.0}
RE = 2.1        # the PND radius, l0
BETA = 0.97


def _pnd(pos, kind, n_own, ptr, idx):
    out = np.zeros(n_own)
    number_density(pos, kind, ptr, idx, RE, np.array([True, True, True]), out)
    return out


def _patch(wall_normal=(0.0, 1.0), buried=True):
    """A 2D wetted patch on a wall: 10 x 5 fluid particles (l0 = 1) over 3 wall rows,
    the wall 30 wide; the right-hand line particle (9, 0.5) sunk into the pocket
    between the wall particles at x = 9 and 10 (to (9.5, -0.1): n = 1.02 n0) when ``buried``.
    The whole patch is rotated so that the wall's normal is ``wall_normal``."""
    fluid = np.array([[i, j + 0.5] for j in range(5) for i in range(10)], float)
    line = 9                                   # (9, 0.5): the right-hand end of the first layer
    if buried:
        fluid[line] = [9.5, -0.1]
    wall = np.array([[i, -(k + 0.5)] for k in range(3) for i in range(-10, 20)], float)
    pos = np.vstack([fluid, wall])
    kind = np.r_[np.zeros(len(fluid), np.int8), np.ones(len(wall), np.int8)]
    nw = np.asarray(wall_normal, float)
    rot = np.array([[nw[1], nw[0]], [-nw[0], nw[1]]])     # +y -> wall_normal
    pos = pos @ rot.T
    normal = np.zeros_like(pos)
    normal[kind == 1] = nw
    return pos, kind, normal, line, len(fluid)


def _n0():
    """n0 of the full square lattice (l0 = 1), at its centre particle."""
    lat = np.array([[0.0, 0.0]] + [[i, j] for i in range(-5, 6) for j in range(-5, 6) if i or j], float)
    ptr, idx = brute_force_lists(lat, 1, RE)
    return _pnd(lat, np.zeros(len(lat), np.int8), 1, ptr, idx)[0]


@pytest.mark.parametrize("wall_normal", [(0.0, 1.0), (1.0, 0.0), (-math.sqrt(0.5), math.sqrt(0.5))])
def test_a_buried_line_particle_with_n_near_n0_is_found_by_its_place(wall_normal):
    """The line particle sunk into the wall's pocket has n >= beta n0 (the PND
    test does not flag it), but it is the one outermost first-layer particle on its
    side; on any wall orientation the same two particles (one per line) are found."""
    pos, kind, normal, line, nf = _patch(wall_normal)
    n_all = len(pos)
    ptr, idx = brute_force_lists(pos, n_all, 3.2)
    n0 = _n0()
    pnd = _pnd(pos, kind, n_all, ptr, idx)
    assert pnd[line] / n0 >= BETA               # buried: not a free-surface particle by its own PND
    out = np.zeros(n_all, np.bool_)
    line_particles(pos, kind, normal, ptr, idx, pnd, 1.03 * n0, 3.1, 1.0, 0.5, 0.85, out)
    assert set(np.flatnonzero(out)) == {0, line}   # the left end (0, 0.5) and the buried right end
    squeezed = pnd.copy()
    squeezed[line] = 1.03 * n0                     # compressed: left to the PND test (its PPE row pushes back)
    line_particles(pos, kind, normal, ptr, idx, squeezed, 1.03 * n0, 3.1, 1.0, 0.5, 0.85, out)
    assert set(np.flatnonzero(out)) == {0}


def test_the_line_particle_unburied_and_the_rows_above_it_are_not_doubled():
    """Without the burial the same two first-layer ends are found; no particle of a
    higher row (h >= l0/2 above the first layer) and no interior one is."""
    pos, kind, normal, line, nf = _patch(buried=False)
    ptr, idx = brute_force_lists(pos, len(pos), 3.2)
    out = np.zeros(len(pos), np.bool_)
    line_particles(pos, kind, normal, ptr, idx, np.zeros(len(pos)), 1.0, 3.1, 1.0, 0.5, 0.85, out)
    assert set(np.flatnonzero(out)) == {0, line}


def test_a_particle_lifted_over_the_line_does_not_hide_the_first_layer_particle_below():
    """The receding 120 deg line's overhang (measured at R/l0 = 20, 5 ms): the
    outermost particle rides up to 0.5 l0 above the first layer, 0.66 l0 beyond
    the first layer's end; that end is still the line particle."""
    pos, kind, normal, line, nf = _patch(buried=False)
    pos[line] = [9.66, 1.02]                   # lifted: h = 0.52 l0 above the first layer
    pos[8] = [9.0, 0.43]
    ptr, idx = brute_force_lists(pos, len(pos), 3.2)
    out = np.zeros(len(pos), np.bool_)
    line_particles(pos, kind, normal, ptr, idx, np.zeros(len(pos)), 1.0, 3.1, 1.0, 0.5, 0.85, out)
    assert set(np.flatnonzero(out)) == {0, 8}


def test_the_kept_line_particle_is_in_the_young_band():
    """In the Dirichlet set extended by ``line_particle = "outermost"`` the buried
    particle gets a band weight psi > 0 from ``local_contact_angle`` (the Young
    term's band), where the PND flags alone leave it out (psi = 0)."""
    from mpsmpi.effects.surface_tension.contact_line import OutermostLineParticle

    pos, kind, normal, line, nf = _patch()
    n_all = len(pos)
    ptr, idx = brute_force_lists(pos, n_all, 3.2)
    pnd = _pnd(pos, kind, n_all, ptr, idx)
    flagged = (pnd < BETA * _n0()) & (kind == 0)

    class State:
        pass

    st, st.ctx = State(), State()
    st.pos, st.kind, st.normal, st.ptr, st.idx, st.n_own, st.pnd = pos, kind, normal, ptr, idx, n_all, pnd
    st.ctx.n0 = _n0()
    kept = OutermostLineParticle(3.1, 1.0)(st, flagged)
    assert kept[line] and not flagged[line]
    assert (kept & ~flagged).sum() == 1 and np.all(kept[flagged])
    nfit = np.zeros_like(pos)
    nfit[:, 0] = 1.0        # an outward normal along the wall: theta_i = 90 deg
    for sel, inside in ((flagged, False), (kept, True)):
        th, psi = np.zeros(n_all), np.zeros(n_all)
        local_contact_angle(pos, kind, normal, ptr, idx, nfit, np.zeros(n_all), sel, 3.1, 1.0, th, psi)
        assert (psi[line] > 0) == inside
        if inside:
            assert psi[line] == pytest.approx(2.0 / 3.1)      # h = 0: psi = 2 / band sin(90 deg)


def test_the_key_defaults_to_the_pnd_flag_and_is_checked():
    assert parse_scene(scene_dict(**WET)).wetting.line_particle == "flag"
    sc = parse_scene(scene_dict(**{**WET, "wetting.line_particle": "outermost"}))
    assert sc.wetting.line_particle == "outermost"


@pytest.mark.parametrize("over, key, reason", [
    ({"wetting.line_particle": "lowest"}, "wetting.line_particle", "must be one of"),
    ({"wetting.line_particle": "outermost", "surface_tension.coupling": "force"}, "wetting.line_particle",
     "coupling = 'pressure'"),
])
def test_bad_line_particle_values_name_the_key(over, key, reason):
    assert_refused(scene_dict(**{**WET, **over}), key, reason)


def _drop(over):
    from mpsmpi.scene import read_toml, set_dotted

    path = "jobs/wetting_spread.toml"
    data, text = read_toml(path)
    for k, v in {"l0": 1e-4, "domain.lo": [-3e-3, -1e-3], "wetting.line_particle": "outermost",
                 "wetting.contact_angle": 120.0, **over}.items():
        data = set_dotted(data, k, v)
    return data, path, text


@pytest.mark.parametrize("choice, kept", [("outermost", True), ("flag", False)])
def test_the_stepper_keeps_a_line_particle_the_pnd_test_misses_in_the_dirichlet_set(choice, kept):
    """R/l0 = 10, 120 deg, 20 steps, the stepper's PND flags of the line particles
    cleared (as when the particle is buried: n >= beta n0): with ``"outermost"``
    both lines' particles are in the PPE's free-surface set at every step's
    predictor and in the particles' kept flags, with ``"flag"`` they are not."""
    from mpi4py import MPI

    from mpsmpi.stepper import Simulation

    data, path, text = _drop({"wetting.line_particle": choice})
    sim = Simulation(parse_scene(data, path, text), MPI.COMM_SELF)
    l0 = sim.scene.l0
    flags, predictor = sim._surface_flags, sim._surface_at_predictor
    lines, seen = {}, []

    def line_of(st, pnd):
        line = np.zeros(st.n_own, np.bool_)
        line_particles(st.pos, st.kind, st.normal, st.ptr, st.idx, pnd, 1.03 * sim.ctx.n0, 3.1 * l0, l0,
                       0.5 * l0, 0.85 * l0, line)
        return line

    def buried(st, pnd):
        line = lines[id(st)] = line_of(st, pnd)
        return flags(st, pnd) & ~line

    def check(st):
        predictor(st)
        line = lines[id(st)]
        seen.append((int(line.sum()), bool(np.all(st.surface[line] == kept))))

    sim._surface_flags, sim._surface_at_predictor = buried, check
    for _ in range(20):
        sim.step()
        assert np.all(sim.parts.surface[lines.popitem()[1]] == kept)
    sim.ppe.destroy()
    assert len(seen) == 20 and all(n >= 2 and ok for n, ok in seen), seen


@pytest.mark.mpi
@pytest.mark.slow
def test_the_kept_line_particle_agrees_on_1_and_2_ranks():
    """The line particles' test reads halo neighbours: a 120 deg drop, R/l0 = 10,
    moved to x in [0, 2] mm, the slab edge put at x = 1 l0 (the balanced edge
    falls near the drop's middle): the left line particle (x = l0/2) on one
    rank, the fluid inside it on the other; 30 steps on 1 and 2 ranks."""
    from tests.helpers import compare_rank_counts

    data, path, text = _drop({"shifting.speed": "flow"})
    data["fluid"][0]["center"] = [1.0e-3, 0.0]
    data["fluid"][0]["clip_lo"] = [0.0, 0.0]

    found = {}

    def edge_at_the_line(sim, layout):
        if sim.size == 2:
            sim.decomposition.edges = np.array([-np.inf, 1.0e-4, np.inf])
        line_of = sim.effects[[e.name for e in sim.effects].index("surface_tension")].extend_surface
        predictor, steps = sim._surface_at_predictor, found.setdefault(sim.size, [])

        def record(st):     # the line particles (by gid) each step, over every rank
            predictor(st)
            gids = st.gid[:st.n_own][line_of(st, np.zeros(st.n_own, np.bool_))]
            steps.append(sorted(np.concatenate(sim.comm.allgather(gids)).tolist()))

        sim._surface_at_predictor = record

    par, ser = compare_rank_counts(parse_scene(data, path, text), 30, edge_at_the_line)
    assert par.decomposition.edges[1] == 1.0e-4       # not rebalanced away within the 30 steps
    assert len(found[1]) == 30 and found[2] == found[1] and all(len(g) == 2 for g in found[1])
