"""Small builders shared by the tests (lattices, scene dicts, the 1-vs-N-rank comparison)."""
import numpy as np


def square_lattice(n, l0=1.0, d=2):
    """(n^d, d) nodes of a square/cubic lattice centred on the origin."""
    ax = (np.arange(n) - (n - 1) / 2) * l0
    g = np.meshgrid(*([ax] * d), indexing="ij")
    return np.stack([x.ravel() for x in g], axis=1)


def brute_force_lists(pos, n_own, radius):
    """Brute-force neighbour lists (CSR ptr, idx) of the first ``n_own`` points of ``pos`` within
    ``radius`` (self excluded): the reference the kernels' tests build their inputs with."""
    ptr, idx = [0], []
    for i in range(n_own):
        r = np.linalg.norm(pos - pos[i], axis=1)
        idx += [j for j in np.flatnonzero(r < radius) if j != i]
        ptr.append(len(idx))
    return np.array(ptr, np.int64), np.array(idx, np.int64)


def scene_dict(**over):
    """A small valid 2D tank scene as a dict (dotted keys in ``over`` are set)."""
    from mpsmpi.scene import set_dotted

    data = {
        "name": "pool", "dim": 2, "l0": 0.01,
        "domain": {"lo": [-0.1, -0.1], "hi": [0.3, 0.3]},
        "time": {"t_end": 0.01, "dt_max": 1e-3},
        "gravity": {"g": [0.0, -9.81]},
        "pressure": {"source": "mixed", "relaxation": 0.01},
        "fluid": [{"shape": "rectangle", "lo": [0.0, 0.0], "hi": [0.2, 0.1]}],
        "wall": [{"shape": "tank", "lo": [0.0, 0.0], "hi": [0.2, 0.2]}],
    }
    for k, v in over.items():
        data = set_dotted(data, k, v)
    return data


def assert_refused(data, key, reason, path="s.toml"):
    """``parse_scene(data, path)`` refuses the scene with one line ``path: key: ...`` containing ``reason``."""
    import pytest

    from mpsmpi.scene import SceneError, parse_scene

    with pytest.raises(SceneError) as e:
        parse_scene(data, path)
    msg = str(e.value)
    assert f"{path}: {key}:" in msg and reason in msg and "\n" not in msg


def one_rank_checkpoint(scene, path, comm):
    """Rank 0 runs one step of ``scene`` alone (COMM_SELF) and checkpoints it to ``path``; every rank waits."""
    from mpi4py import MPI

    from mpsmpi.checkpoint import write_checkpoint
    from mpsmpi.stepper import Simulation

    if comm.rank == 0:
        one = Simulation(scene, MPI.COMM_SELF)
        one.step()
        write_checkpoint(path, one, frames=1, next_frame=0.02, last_frame_step=0, wall_s=0.0)
        one.ppe.destroy()
    comm.Barrier()


def _gathered_state(sim):
    """(gid, position, pressure) of every particle of a run, gathered and sorted by gid."""
    p = sim.parts
    g = sim.comm.allgather((p.gid, p.pos, p.pressure))
    gid = np.concatenate([a[0] for a in g])
    order = np.argsort(gid)
    return gid[order], np.concatenate([a[1] for a in g])[order], np.concatenate([a[2] for a in g])[order]


def compare_rank_counts(scene, steps, prepare=None):
    """Run ``scene`` for ``steps`` on COMM_WORLD and on one rank; assert they agree.

    ``prepare(sim, layout)``, if given, is called on both simulations before the
    first step, with the decomposition of the parallel one (to place particles
    relative to its slabs or boxes).

    Positions must agree within 1e-6 l0 and pressures within 1e-5 of their
    maximum (the tolerance argument is in tests/test_parallel.py). Returns the
    (parallel, serial) simulations for further checks.
    """
    from mpi4py import MPI

    from mpsmpi.stepper import Simulation

    comm = MPI.COMM_WORLD
    par = Simulation(scene, comm)
    ser = Simulation(scene, MPI.COMM_SELF)
    if prepare is not None:
        prepare(par, par.decomposition)
        prepare(ser, par.decomposition)
    try:
        for _ in range(steps):
            par.step()
            ser.step()
        g2, x2, p2 = _gathered_state(par)
        g1, x1, p1 = _gathered_state(ser)
    finally:
        par.ppe.destroy()
        ser.ppe.destroy()
    assert np.array_equal(g1, g2)
    dx = np.abs(x1 - x2).max() / scene.l0
    dp = np.abs(p1 - p2).max() / max(np.abs(p1).max(), 1e-300)
    if comm.rank == 0:
        print(f"{scene.name}: {steps} steps, 1 vs {comm.size} ranks: max |dx|/l0 = {dx:.2e}, max |dP|/Pmax = {dp:.2e}")
    assert dx < 1e-6 and dp < 1e-5
    return par, ser


def kept_system(sim):
    """The last pressure system of ``sim`` (``sim.ppe.keep_system = True`` before the step) as a dense matrix."""
    indptr, cols, vals = sim.ppe.last_system[:3]
    n = len(indptr) - 1
    A = np.zeros((n, n))
    for i in range(n):
        A[i, cols[indptr[i]:indptr[i + 1]]] = vals[indptr[i]:indptr[i + 1]]
    return A
