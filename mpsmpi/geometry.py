"""Initial particle lattices: fluid shapes, walls with wall and dummy layers.

Every shape is filled on one square (cubic) lattice of spacing ``l0`` whose
nodes sit at ``(k + 1/2) l0`` from the shape's reference point, so a shape
that is mirror-symmetric in the scene is mirror-symmetric in its particles
(an asymmetric initial lattice is one cause of the symmetry loss the study
reports). Walls extend the same lattice outward: ``layers`` rows of wall
particles (in PND and the pressure system) and ``dummy_layers`` rows of dummy
particles (PND only) beyond them.
"""
from __future__ import annotations

import math

import numpy as np

from .kernels import DUMMY, FLUID, WALL
from .moving_wall import LiftLaw, block_kinds_and_normals, in_block
from .scene import Fluid, Scene, SceneError, Wall


def _lattice_box(lo, hi, l0):
    """Nodes lo + (k + 1/2) l0 inside [lo, hi] per axis."""
    axes = []
    for a, b in zip(lo, hi):
        n = int(round((b - a) / l0))
        axes.append(a + (np.arange(n) + 0.5) * l0)
    grids = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1)


def fluid_particles(f: Fluid, l0: float):
    """Positions (n, d) and velocities (n, d) of one fluid shape."""
    if f.shape == "rectangle":
        pos = _lattice_box(f.lo, f.hi, l0)
    else:
        c = np.asarray(f.center)
        ax = np.asarray(f.semi_axes)
        # symmetric offsets (k + 1/2) l0 about the centre, both signs
        half = [np.arange(int(np.ceil(r / l0)) + 1) + 0.5 for r in ax]
        axes = [np.concatenate([-h[::-1], h]) * l0 for h in half]
        grids = np.meshgrid(*axes, indexing="ij")
        off = np.stack([g.ravel() for g in grids], axis=1)
        inside = ((off / ax) ** 2).sum(axis=1) <= 1.0 + 1e-12
        pos = c + off[inside]
    if f.clip_lo is not None:
        pos = pos[np.all(pos >= np.asarray(f.clip_lo), axis=1)]
    if f.clip_hi is not None:
        pos = pos[np.all(pos <= np.asarray(f.clip_hi), axis=1)]
    return pos, initial_velocity(f, pos)


def initial_velocity(f: Fluid, pos):
    """The initial velocity (m/s) of fluid shape ``f`` at the positions ``pos`` (n, d):
    its uniform ``velocity`` plus its ``velocity_field`` (zero where it gives none)."""
    vel = np.zeros_like(pos)
    if f.velocity is not None:
        vel[:] = f.velocity
    if f.velocity_field is not None:
        vel += mode_velocity(pos, np.asarray(f.center), float(np.mean(f.semi_axes)),
                             f.velocity_field.mode, f.velocity_field.amplitude,
                             math.radians(f.velocity_field.angle))
    return vel


def mode_velocity(pos, center, radius, mode, amplitude, angle=0.0):
    """Potential flow that starts surface mode n of a drop of radius R about ``center`` (m/s).

    2D (Lamb 1932, the cylinder analogue of sec. 275): ``phi = (U R / n) (r/R)^n cos(n (theta - alpha))``,
    theta from the x axis, ``angle`` alpha (rad) the direction of the first antinode; for n = 2
    and alpha = 0, u = U/R (x, -y). With the complex potential ``w = (U R / n) (z e^{-i alpha} / R)^n``,
    ``u - i v = dw/dz = U (z e^{-i alpha} / R)^(n-1) e^{-i alpha}``.

    3D (Lamb 1932, sec. 275, axisymmetric mode): ``phi = (U R / n) (r/R)^n P_n(cos theta)``
    with theta measured from the **x axis** (the drop is stretched along x at t = 0,
    as in 2D, so the stepper's deformation (Ixx - Iyy)/(Ixx + Iyy) reads the mode);
    for n = 2, u = U/R (x, -y/2, -z/2).

    Both are harmonic (div u = 0) and give the radial speed u_r = U at the pole
    (r = R on the x axis). ``amplitude`` = U in m/s, ``radius`` R in m.
    """
    xi = (np.asarray(pos, float) - np.asarray(center, float)) / radius
    vel = np.zeros_like(xi)
    if xi.shape[1] == 2:
        z = xi[:, 0] + 1j * xi[:, 1]
        # d/dx of Re(z^n) R/n = Re(z^(n-1)); d/dy = -Im(z^(n-1))
        zn1 = z ** (mode - 1)
        if angle != 0.0:
            # the turned mode (kept out of the aligned one, whose bits it would otherwise touch)
            turn = complex(math.cos(angle), -math.sin(angle))
            zn1 = (z * turn) ** (mode - 1) * turn
        vel[:, 0] = amplitude * zn1.real
        vel[:, 1] = -amplitude * zn1.imag
        return vel
    if angle != 0.0:
        raise ValueError("a turned mode is 2D only")
    _, grad = solid_harmonic(xi, mode)
    return amplitude / mode * grad


def solid_harmonic(xi, n):
    """Axisymmetric solid harmonic ``S_n = r^n P_n(x/r)`` about the x axis and its gradient.

    Legendre's recurrence multiplied by r^(n+1):
    ``(k+1) S_{k+1} = (2k+1) x S_k - k r^2 S_{k-1}``, S_0 = 1, S_1 = x, differentiated
    term by term for the gradient. ``xi`` (m, 3) dimensionless; returns (S_n (m,), grad (m, 3)).
    """
    x = xi[:, 0]
    r2 = (xi ** 2).sum(axis=1)
    ex = np.zeros_like(xi)
    ex[:, 0] = 1.0
    s_prev, g_prev = np.ones_like(x), np.zeros_like(xi)
    s, g = x.copy(), ex.copy()
    if n == 0:
        return s_prev, g_prev
    for k in range(1, n):
        s_next = ((2 * k + 1) * x * s - k * r2 * s_prev) / (k + 1)
        g_next = ((2 * k + 1) * (ex * s[:, None] + x[:, None] * g)
                  - k * (2 * xi * s_prev[:, None] + r2[:, None] * g_prev)) / (k + 1)
        s_prev, g_prev, s, g = s, g, s_next, g_next
    return s, g


def wall_particles(w: Wall, l0: float, dim: int):
    """Positions and kinds of one wall: inner region [lo, hi] stays free.

    tank: bottom and side walls, open at the top (the last axis is "up");
    box: closed on every side; floor: a slab below lo[-1] spanning lo..hi along
    the other axes.
    """
    nl = w.layers + w.dummy_layers
    t = nl * l0
    lo = np.asarray(w.lo, float)
    hi = np.asarray(w.hi, float)
    if w.shape == "floor":
        olo = lo.copy()
        ohi = hi.copy()
        olo[-1] = lo[-1] - t
        ohi[-1] = lo[-1]
        pos = _lattice_box(olo, ohi, l0)
        depth = lo[-1] - pos[:, -1]
    else:
        olo = lo - t
        ohi = hi + t
        if w.shape == "tank":
            ohi[-1] = hi[-1]
        pos = _lattice_box(olo, ohi, l0)
        # distance outside the inner region along the worst axis
        below = np.maximum(lo - pos, 0.0)
        above = np.maximum(pos - hi, 0.0)
        if w.shape == "tank":
            above[:, -1] = 0.0
        depth = np.maximum(below, above).max(axis=1)
        keep = depth > 0
        pos, depth = pos[keep], depth[keep]
    kind = np.where(depth < w.layers * l0, WALL, DUMMY).astype(np.int8)
    return pos, kind, _wall_normals(w, pos)


def _wall_normals(w: Wall, pos):
    """Unit normal of the wall face nearest to each wall particle, pointing into
    the free region (corners get the bisector)."""
    lo = np.asarray(w.lo, float)
    hi = np.asarray(w.hi, float)
    below = np.maximum(lo - pos, 0.0)
    above = np.maximum(pos - hi, 0.0)
    if w.shape == "floor":
        below[:, :-1] = 0.0
        above[:] = 0.0
    elif w.shape == "tank":
        above[:, -1] = 0.0
    inward = below - above
    norm = np.linalg.norm(inward, axis=1, keepdims=True)
    return np.where(norm > 0, inward / np.where(norm > 0, norm, 1.0), 0.0)


def gate_particles(g, l0: float):
    """Positions, velocities, kinds and normals of one ``[[gate]]`` block: the lattice filling
    [lo, hi] (mpsmpi/moving_wall.py), moving at its lift law's velocity at t = 0."""
    pos = _lattice_box(g.lo, g.hi, l0)
    kind, normal = block_kinds_and_normals(g.lo, g.hi, pos, g.layers, l0, WALL, DUMMY)
    vel = np.zeros_like(pos)
    vel[:, -1] = LiftLaw(g).velocity(0.0)
    return pos, vel, kind, normal


def build_particles(scene: Scene):
    """All initial particles of a scene: (pos, vel, kind, wall_normal), fluid first,
    the gates' blocks last.

    ``wall_normal`` is the unit normal of the nearest wall face (into the
    fluid side) for wall and dummy particles, zero for fluid.

    Raises SceneError when a fluid particle overlaps a wall particle or two
    fluid shapes overlap.
    """
    l0, d = scene.l0, scene.dim
    fp, fv = [], []
    for f in scene.fluids:
        p, v = fluid_particles(f, l0)
        fp.append(p)
        fv.append(v)
    pos_f = np.concatenate(fp) if fp else np.zeros((0, d))
    vel_f = np.concatenate(fv) if fv else np.zeros((0, d))
    wp, wk, wn = [np.zeros((0, d))], [np.zeros(0, np.int8)], [np.zeros((0, d))]
    for w in scene.walls:
        p, k, nrm = wall_particles(w, l0, d)
        wp.append(p)
        wk.append(k)
        wn.append(nrm)
    pos_w = np.concatenate(wp)
    kind_w = np.concatenate(wk)
    pos_w, uniq = _unique_rows(pos_w, l0)
    kind_w = kind_w[uniq]
    normal_w = np.concatenate(wn)[uniq]

    _check_overlap(scene, pos_f, pos_f, "fluid shapes overlap", same=True)
    _check_overlap(scene, pos_f, pos_w, "fluid overlaps a wall")
    vel_w = np.zeros_like(pos_w)
    if scene.gates:
        pos_w, vel_w, kind_w, normal_w = _with_gates(scene, pos_f, pos_w, kind_w, normal_w)
    pos = np.concatenate([pos_f, pos_w])
    vel = np.concatenate([vel_f, vel_w])
    kind = np.concatenate([np.full(len(pos_f), FLUID, np.int8), kind_w])
    lo, hi = np.asarray(scene.domain_lo), np.asarray(scene.domain_hi)
    out = np.any((pos < lo) | (pos > hi), axis=1)
    if out.any():
        raise SceneError(scene.path, "domain", f"{int(out.sum())} particles lie outside the domain")
    normal = np.concatenate([np.zeros_like(pos_f), normal_w])
    return pos, vel, kind, normal


def _with_gates(scene, pos_f, pos_w, kind_w, normal_w):
    """The wall arrays with every gate's block appended (after the walls' de-duplication: a
    gate particle must not be merged into a fixed wall); a block overlapping the fluid, a
    wall or another gate, or lifted through a wall, is refused."""
    gp, gv, gk, gn = zip(*(gate_particles(g, scene.l0) for g in scene.gates))
    for k, (g, p) in enumerate(zip(scene.gates, gp)):
        where = f"gate[{k}]"
        # MovingWalls finds a gate's particles as the non-fluid ones inside its block: no other may be there
        for other, what in ((pos_f, "fluid"), (pos_w, "a wall")):
            inside = in_block(other, g.lo, g.hi)
            if inside.any():
                raise SceneError(scene.path, where, f"the block holds particles of {what} "
                                                    f"(at {other[inside][0].tolist()})")
        # nothing moves a fixed wall out of the lift's way: a block lifted into one would sit on its particles
        top = np.array(g.hi, float)
        top[-1] += g.stroke
        swept = in_block(pos_w, g.lo, top)
        if swept.any():
            raise SceneError(scene.path, f"{where}.stroke", f"lifts the block through a wall "
                                                            f"(its particle at {pos_w[swept][0].tolist()})")
        _check_overlap(scene, pos_f, p, "fluid overlaps a gate", key=where)
        others = np.concatenate([pos_w] + [q for m, q in enumerate(gp) if m < k])
        _check_overlap(scene, p, others, "the block overlaps a wall or another gate", key=where,
                       who="gate particle")
    pos_w = np.concatenate([pos_w, *gp])
    vel_w = np.concatenate([np.zeros((len(kind_w), pos_w.shape[1])), *gv])
    return pos_w, vel_w, np.concatenate([kind_w, *gk]), np.concatenate([normal_w, *gn])


def _unique_rows(pos, l0):
    """Drop duplicated wall nodes (two walls sharing a corner)."""
    if len(pos) == 0:
        return pos, np.zeros(0, np.int64)
    key = np.round(pos / (0.25 * l0)).astype(np.int64)
    _, idx = np.unique(key, axis=0, return_index=True)
    idx = np.sort(idx)
    return pos[idx], idx


def _check_overlap(scene, a, b, what, same=False, key="fluid", who="fluid particle"):
    from .kernels.neighbours import build_neighbour_list

    if len(a) == 0 or len(b) == 0:
        return
    if same:
        bins = np.round(a / (0.25 * scene.l0)).astype(np.int64)
        if len(np.unique(bins, axis=0)) != len(a):
            raise SceneError(scene.path, key, what)
        return
    pos = np.concatenate([a, b])
    gid = np.arange(len(pos), dtype=np.int64)
    ptr, idx = build_neighbour_list(pos, gid, len(a), 0.5 * scene.l0)
    hit = idx[idx >= len(a)]
    if len(hit):
        i = int(np.searchsorted(ptr, np.nonzero(idx >= len(a))[0][0], side="right") - 1)
        raise SceneError(scene.path, key, f"{what} ({who} at {a[i].tolist()})")
