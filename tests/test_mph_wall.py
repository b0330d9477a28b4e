"""The MPH pressure's smooth wall (``[pressure] wall = "smooth"``, mpsmpi/kernels/mph_wall.py): fast checks.

omega is the registry-averaged kernel sum of one wall layer; a fluid particle
sliding along a flat wall lattice reads the same wall density everywhere
(the particle wall's share corrugates); the wall's gradient is the derivative
of its density; the key belongs to model = "mph", a run with it has no wall
pressure and an SPD system.
"""
import math

import numpy as np
import pytest
from mpi4py import MPI

from helpers import kept_system
from mpsmpi.kernels import DUMMY, FLUID, WALL
from mpsmpi.kernels.mph_wall import layer_weight, wall_axes, wall_terms
from mpsmpi.kernels.neighbours import build_neighbour_list
from mpsmpi.pressure_mph import RADIUS
from mpsmpi.scene import parse_scene
from mpsmpi.stepper import Simulation

H = RADIUS       # l0 = 1


def w_p(r):
    return np.where(r < H, (1.0 - r / H) ** 2, 0.0)


@pytest.mark.parametrize("d", [2, 3])
def test_omega_is_the_registry_averaged_sum_of_one_wall_layer(d):
    """eq. (2): omega(delta) = the mean over the layer's offset of sum_m w_p(|(m + xi, delta)|), and
    omega' its derivative."""
    xi = (np.arange(64) + 0.5) / 64
    m = np.arange(-3, 4)
    for delta in (0.0, 0.3, 0.76, 1.0, 1.5, 1.74):
        if d == 2:
            t = (m[None, :] + xi[:, None]).ravel()
            mean = w_p(np.sqrt(t ** 2 + delta ** 2)).sum() / len(xi)
        else:
            # every lattice point (m1 + xi1, m2 + xi2), averaged over the offsets (xi1, xi2)
            a, b = np.meshgrid(xi, xi)
            pts = np.stack(np.meshgrid(m, m), -1).reshape(-1, 2)
            off = np.stack([a.ravel(), b.ravel()], -1)
            tt = (pts[None, :, :] + off[:, None, :]).reshape(-1, 2)
            mean = w_p(np.sqrt((tt ** 2).sum(axis=1) + delta ** 2)).sum() / len(off)
        om, dom = layer_weight(delta, H, 1.0, d)
        assert om == pytest.approx(mean, rel=2e-3, abs=1e-6)
        e = 1e-6
        fd = (layer_weight(delta + e, H, 1.0, d)[0] - layer_weight(delta - e, H, 1.0, d)[0]) / (2 * e)
        assert dom == pytest.approx(fd, rel=1e-5, abs=1e-8)
    assert layer_weight(H, H, 1.0, d) == (0.0, 0.0)


def floor(d, width=12, layers=4):
    """A floor lattice (top layer at height 0, normal +y / +z): the first layer WALL, deeper ones DUMMY."""
    ax = [np.arange(-width, width + 1.0)] * (d - 1) + [-np.arange(layers, dtype=float)]
    pos = np.stack(np.meshgrid(*ax, indexing="ij"), -1).reshape(-1, d)
    kind = np.where(pos[:, -1] == 0.0, WALL, DUMMY).astype(np.int8)
    normal = np.zeros_like(pos)
    normal[:, -1] = 1.0
    return pos, kind, normal


def wall_share(pos, kind, normal, i):
    ptr, idx = build_neighbour_list(pos, np.arange(len(pos)), len(pos), 3.6)
    axis, sign = wall_axes(kind, normal)
    dens, grad, rate = np.zeros(1), np.zeros((1, pos.shape[1])), np.zeros(1)
    wall_terms(pos, np.zeros_like(pos), kind, axis, sign, ptr, idx, H, 1.0, np.array([i]), dens, grad, rate)
    return dens[0], grad[0]


@pytest.mark.parametrize("d", [2, 3])
def test_a_particle_sliding_along_a_flat_wall_reads_the_same_wall_density(d):
    """The smooth share is sum_k omega(h + k) wherever the particle stands; the particle kernel's share
    (the MPH pressure's with wall = "particles") changes along the lattice by more than 1 %."""
    wpos, wkind, wnormal = floor(d)
    height = 0.8
    expect = sum(layer_weight(height + k, H, 1.0, d)[0] for k in range(4))
    smooth, particle = [], []
    for s in np.linspace(0.0, 1.0, 11):
        x = np.zeros((1, d))
        x[0, 0] = s
        x[0, -1] = height
        pos = np.vstack([x, wpos])
        kind = np.concatenate([[FLUID], wkind]).astype(np.int8)
        normal = np.vstack([np.zeros((1, d)), wnormal])
        dens, grad = wall_share(pos, kind, normal, 0)
        smooth.append(dens)
        assert np.abs(grad[:-1]).max() < 1e-12          # no tangential push on a flat wall
        r = np.sqrt(((wpos - x) ** 2).sum(axis=1))
        particle.append(w_p(r).sum())
    assert np.ptp(smooth) < 1e-12 * expect
    assert smooth[0] == pytest.approx(expect, rel=1e-12)
    assert np.ptp(particle) > 0.01 * expect


def test_the_wall_gradient_is_the_derivative_of_the_wall_density():
    """grad_i sum_j W_ij by central differences, near a flat face (smoothed) and a corner particle whose
    normal is the bisector (the particle kernel)."""
    d = 2
    wpos, wkind, wnormal = floor(d, width=6)
    corner = np.array([[0.3, 0.0]])
    wpos = np.vstack([wpos, corner + [7.0, 0.0]])
    wkind = np.concatenate([wkind, [WALL]]).astype(np.int8)
    wnormal = np.vstack([wnormal, [[-math.sqrt(0.5), math.sqrt(0.5)]]])
    rng = np.random.default_rng(5)
    for x in ([0.37, 0.81], [2.9, 1.4], [6.2, 0.9]):
        x = np.array([x]) + rng.uniform(-0.05, 0.05, (1, d))
        kind = np.concatenate([[FLUID], wkind]).astype(np.int8)
        normal = np.vstack([np.zeros((1, d)), wnormal])
        _, grad = wall_share(np.vstack([x, wpos]), kind, normal, 0)
        fd = np.zeros(d)
        for a in range(d):
            e = np.zeros((1, d))
            e[0, a] = 1e-6
            fd[a] = (wall_share(np.vstack([x + e, wpos]), kind, normal, 0)[0]
                     - wall_share(np.vstack([x - e, wpos]), kind, normal, 0)[0]) / 2e-6
        assert grad == pytest.approx(fd, rel=1e-5, abs=1e-8)


def floor_scene(d=2, **pressure):
    p = {"model": "mph", "bulk_modulus": 1.0e5, "bulk_viscosity": 1.0e-3, "rtol": 1e-12, "wall": "smooth"}
    p.update(pressure)
    lo, hi = [-0.03] * d, [0.03] * d
    return parse_scene({
        "name": "mph_floor", "dim": d, "l0": 1.0e-3,
        "domain": {"lo": lo, "hi": hi},
        "time": {"t_end": 1.0, "dt_max": 1.0e-4},
        "gravity": {"g": [0.0] * (d - 1) + [-9.81]},
        "pressure": p,
        "parallel": {"rebalance_every": 0},
        "fluid": [{"shape": "rectangle" if d == 2 else "box", "lo": [-0.006] * (d - 1) + [0.0],
                   "hi": [0.006] * (d - 1) + [0.008]}],
        "wall": [{"shape": "floor", "lo": [-0.012] * (d - 1) + [0.0], "hi": [0.012] * (d - 1) + [0.02]}],
    })


def test_the_smooth_wall_carries_no_pressure_and_the_system_stays_spd():
    from mpsmpi.params import SceneError

    with pytest.raises(SceneError, match="applies to model = 'mph' only"):
        floor_scene(model="mps", bulk_modulus=0.0, bulk_viscosity=0.0)
    sim = Simulation(floor_scene(), MPI.COMM_SELF)
    sim.parts.pos[sim.parts.kind == FLUID] *= 0.99       # compressed against the floor
    sim.ppe.keep_system = True
    sim.step()
    p = sim.parts
    assert np.abs(p.pressure[p.kind != FLUID]).max() == 0.0
    low = (p.kind == FLUID) & (p.pos[:, -1] < 0.0015) & (np.abs(p.pos[:, 0]) < 0.004)
    assert p.pressure[low].min() > 0.0                     # the floor compresses the first layer
    # the fluid's pair forces cancel: its momentum gains the floor's push on top of gravity's pull
    fl = p.kind == FLUID
    assert p.vel[fl, -1].sum() > -9.81 * sim.t * fl.sum()          # sim.t: the one step's dt
    A = kept_system(sim)
    assert np.abs(A - A.T).max() <= 1e-12 * np.abs(A).max()
    assert np.linalg.eigvalsh(0.5 * (A + A.T)).min() > 0.0
    sim.ppe.destroy()


def test_the_smooth_wall_needs_a_list_that_reaches_along_the_wall():
    """3D without the attraction's long list: 3.33 l0 needed, the list reaches re_lap = 3.1 l0."""
    with pytest.raises(ValueError, match="needs a neighbour list"):
        Simulation(floor_scene(3), MPI.COMM_SELF)


@pytest.mark.mpi(min_size=2)
def test_the_smooth_wall_agrees_between_1_and_2_ranks():
    """The wall's share reads the halo's kinds and normals: a block pressed onto the floor, 8 steps."""
    from helpers import compare_rank_counts

    def prepare(sim, layout):
        fl = sim.parts.kind == FLUID
        sim.parts.pos[fl] *= 0.99
        sim.parts.vel[fl, 0] = 0.01 * np.sin(sim.parts.gid[fl] * 0.7)

    compare_rank_counts(floor_scene(), 8, prepare)
