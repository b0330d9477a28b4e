"""``make stress``: run every hard scene in ``jobs/hard/`` and check it stays sane.

Writes ``results/stress/summary.json`` (the short versions ``--quick`` and
``--max-steps N`` write theirs in ``results/stress/quick/`` and
``results/stress/max_steps_N/``; ``--only`` merges into the summary of its
directory), a JSON list of records with exactly the keys ``case, passed,
steps, t_end, max_speed, volume_change, energy_growth, escaped, nan, wall_s,
reason`` and prints them as a table. A case passes when
the run reached its end time (or, with ``--max-steps``, its step count), saw
no NaN/inf, no fluid particle escaped (out of the domain, through a wall, or
off the connected body), ``|volume_change| < 0.01`` and, where defined,
``energy_growth <= ENERGY_TOL``. Exit code 0 whatever the cases do (it is a
report); 2 on bad arguments.

* ``volume_change``: relative change of ``n_fluid`` and of
  ``pnd_interior_mean`` from the first recorded step, the largest in
  magnitude over the whole run (sign kept): a dip that recovers still counts.
* ``energy_growth``: zero-gravity surface-tension cases only (else null):
  E = kinetic + surface energy of every frame, kinetic = sum m |u|^2 / 2 with
  m = rho l0^d, surface = sigma x perimeter of the particle set
  (:func:`perimeter`, independent of the surface-tension model and of its
  surface flags), averaged over one period of the scene's oscillation
  (:func:`oscillation_period`; the measured E swings with the deformation
  twice a period, docs/journal/stability.md 11); growth = (max of that mean over
  windows after t_ref - the first such window's) / the first window's, with
  t_ref the end of the first period (:func:`reference_time`); in a scene
  without a period (the filament) the same on E itself; null where the run
  has no full window after t_ref.
* ``escaped``: the most over all frames of fluid particles outside the
  domain, through a wall (centre more than l0/2 beyond the wall's inner face),
  or not in the largest connected body (link: distance < LINK_RADIUS l0). In
  scenes whose flow breaks the fluid up (a :class:`HardCase`'s ``breakup``:
  the smallest body and the time from which it breaks up) only particles
  outside every body of at least that size count from that time on.

Every scene in ``jobs/hard/`` is a case; what is particular to one (its
breakup, a scene too coarse to coarsen) is declared in ``PARTICULAR``.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .launch import run_scene

HARD = Path("jobs/hard")
OUT = Path("results/stress")
KEYS = ("case", "passed", "steps", "t_end", "max_speed", "volume_change", "energy_growth", "escaped", "nan",
        "wall_s", "reason")
VOLUME_TOL = 0.01
ENERGY_TOL = 1e-3          # relative growth of E tolerated (perimeter noise: <= 2.5e-4 for 0.1 l0 disorder)
LINK_RADIUS = 2.0          # connectivity radius over l0: a particle is off a body when a whole site (l0) is empty
                           # between (intact drops: nearest neighbour < 1.2 l0; a spreading 10-degree film: < 1.62 l0)
COLOUR_WIDTH = 2.0         # std of the Gaussian colour function over l0 (perimeter estimate)
COLOUR_SPACING = 0.25      # grid spacing of the colour function over l0
MIN_BODY = 10              # in a breakup case a body of >= MIN_BODY particles is not "escaped"
QUICK_STEPS = 200
QUICK_TIME_FRACTION = 0.1
QUICK_AFTER = 1.3          # energy cases' short version runs its first period and this many periods more
                           # (one full averaging window of energy_growth after it)


@dataclass(frozen=True)
class HardCase:
    """A scene of ``jobs/hard/`` (``name``.toml) and what is particular to it.

    ``breakup``: (smallest body that is not "escaped", from time t (s)) for a
    scene whose own flow breaks the fluid up; before t, and in every scene
    without it, every particle off the largest body counts (walls, domain and
    NaN count in every frame of every scene). ``coarsen``: the ``--quick``
    version may run at 2 l0."""

    name: str
    breakup: tuple[int, float] | None = None
    coarsen: bool = True

    @property
    def scene(self) -> Path:
        return HARD / f"{self.name}.toml"


PARTICULAR = (
    HardCase("droplets_colliding", breakup=(MIN_BODY, 0.0)),     # drops pinched off the merging neck
    HardCase("thin_filament", breakup=(MIN_BODY, 0.0)),          # end drops pinched off the retracting filament
    # the run-up jet on the far wall sprays (one-particle drops at l0 = 4 mm) once the surge has hit that wall
    # (fluid x_max within l0 of it from t = 0.105 s, measured); before, every fragment counts
    HardCase("dam_break_wall_impact", breakup=(1, 0.105)),
    HardCase("coarse_droplet", coarsen=False),                   # R/l0 = 5 already; 2x coarser: ~20 particles
)


def cases():
    return sorted(p.stem for p in HARD.glob("*.toml"))


def hard_case(name) -> HardCase:
    """The case ``name``: as declared in PARTICULAR, else a plain one."""
    return next((c for c in PARTICULAR if c.name == name), HardCase(name))


# ---------------------------------------------------------------------------- criteria


def connected_bodies(pos, l0, radius=LINK_RADIUS):
    """Label of the connected body of every particle (links: distance < radius * l0).

    Union-find in numpy: hook the larger root of every link onto the smaller,
    compress paths by pointer jumping, repeat until every link joins equal roots.
    """
    from ..kernels.neighbours import build_neighbour_list

    pos = np.asarray(pos, dtype=np.float64)
    n = len(pos)
    if n == 0:
        return np.zeros(0, np.int64)
    ptr, idx = build_neighbour_list(pos, np.arange(n, dtype=np.int64), n, radius * l0)
    i = np.repeat(np.arange(n), np.diff(ptr))
    j = np.asarray(idx, dtype=np.int64)
    lab = np.arange(n)
    while True:
        ri, rj = lab[i], lab[j]
        diff = ri != rj
        if not diff.any():
            return lab
        np.minimum.at(lab, np.maximum(ri[diff], rj[diff]), np.minimum(ri[diff], rj[diff]))
        while True:
            nxt = lab[lab]
            if np.array_equal(nxt, lab):
                break
            lab = nxt


def count_escaped(pos, l0, lo=None, hi=None, min_body=None, walls=(), radius=LINK_RADIUS):
    """Fluid particles outside [lo, hi], through a wall, or off the main body.

    ``min_body`` None: every particle not in the largest body counts; an
    integer: only particles in bodies smaller than ``min_body`` count.
    ``walls``: (shape, lo, hi) of tanks ("tank": fluid below the top of the
    side walls must stay between them, and above the bottom) and floors
    ("floor": fluid over the floor's span must stay above lo[-1]).
    """
    pos = np.asarray(pos, dtype=np.float64)
    if len(pos) == 0:
        return 0
    bad = ~np.isfinite(pos).all(axis=1)
    if lo is not None:
        bad |= (pos < np.asarray(lo)).any(axis=1) | (pos > np.asarray(hi)).any(axis=1)
    tol = 0.5 * l0
    for shape, wlo, whi in walls:
        wlo, whi = np.asarray(wlo, float), np.asarray(whi, float)
        # the floor slab spans lo..hi along the other axes; beyond its edge fluid may fall freely
        span = ((pos[:, :-1] >= wlo[:-1]) & (pos[:, :-1] <= whi[:-1])).all(axis=1)
        bad |= span & (pos[:, -1] < wlo[-1] - tol)
        if shape == "tank":
            # side walls up to the tank's top (fluid thrown over the top is not through a wall)
            side = ((pos[:, :-1] < wlo[:-1] - tol) | (pos[:, :-1] > whi[:-1] + tol)).any(axis=1)
            bad |= side & (pos[:, -1] < whi[-1])
    ok = ~bad
    lab = np.full(len(pos), -1)
    if ok.any():
        lab[ok] = connected_bodies(pos[ok], l0, radius)
        roots, counts = np.unique(lab[ok], return_counts=True)
        size = dict(zip(roots.tolist(), counts.tolist()))
        if min_body is None:
            keep = roots[np.argmax(counts)]
            bad |= ok & (lab != keep)
        else:
            small = np.array([size.get(int(r), 0) < min_body for r in lab])
            bad |= ok & small
    return int(bad.sum())


def escaped_over_frames(case, sc, t, x):
    """The most :func:`count_escaped` particles over the frames (times ``t``,
    positions ``x[k]``) of a run of ``case``: off the largest body, or from
    the case's breakup time on off every body of its smallest size."""
    walls = [(w.shape, w.lo, w.hi) for w in sc.walls if w.shape in ("tank", "floor")]
    min_body, t_breakup = hard_case(case).breakup or (None, math.inf)
    return max(count_escaped(x[k], sc.l0, sc.domain_lo, sc.domain_hi, min_body if t[k] >= t_breakup else None,
                             walls) for k in range(len(x)))


def volume_change(n_fluid, pnd_interior_mean):
    """Largest-magnitude relative change (from the first value, over the whole
    series) of the particle count and of the mean interior PND; sign kept."""
    out = 0.0
    for s in (n_fluid, pnd_interior_mean):
        s = np.asarray(s, dtype=np.float64)
        if len(s) < 1 or s[0] == 0:
            continue
        c = (s - s[0]) / s[0]
        if not np.isfinite(c).all():
            return math.nan
        k = int(np.argmax(np.abs(c)))
        if abs(c[k]) > abs(out):
            out = float(c[k])
    return out


def colour_field(pos, l0, width=COLOUR_WIDTH, spacing=COLOUR_SPACING):
    """c(x) = sum_j l0^2 G_s(x - x_j) on a grid around a 2D particle set.

    G_s is the normalised Gaussian of std s = width l0, so c ~ 1 inside a
    body of particles at spacing l0 and 0 outside: the particle set's
    indicator function blurred by G_s, whose 0.5 level line lies l0/2 beyond
    the outer particle centres of a flat lattice surface. Separable: c =
    Gx^T Gy with Gx[j, i] = l0 g_s(X_i - x_j). Returns (c, grid spacing h).
    """
    pos = np.asarray(pos, dtype=np.float64)
    s = width * l0
    h = spacing * l0
    pad = 4.0 * s + h
    lo = pos.min(axis=0) - pad
    n = np.ceil((pos.max(axis=0) + pad - lo) / h).astype(int) + 1
    g = [np.exp(-((lo[a] + h * np.arange(n[a]))[None, :] - pos[:, a, None]) ** 2 / (2 * s * s))
         * (l0 / (math.sqrt(2 * math.pi) * s)) for a in range(2)]
    return g[0].T @ g[1], h


def contour_length(f, level, h):
    """Length of the level line f = level of a grid function (spacing h), by
    marching squares: one straight segment per cell between its edge
    crossings (linear interpolation); saddle cells are resolved by the cell's
    mean value."""
    v = np.asarray(f, dtype=np.float64) - level
    a, b, c, d = v[:-1, :-1], v[1:, :-1], v[1:, 1:], v[:-1, 1:]   # corners (0,0) (1,0) (1,1) (0,1)

    def cross(p, q):
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where((p > 0) != (q > 0), p / (p - q), np.nan)

    tb, tr, tt, tl = cross(a, b), cross(b, c), cross(d, c), cross(a, d)
    zero, one = np.zeros_like(a), np.ones_like(a)
    # crossing points in cell units, edges in the order bottom, right, top, left
    pts = np.stack([np.stack([tb, zero], -1), np.stack([one, tr], -1), np.stack([tt, one], -1),
                    np.stack([zero, tl], -1)], axis=-2)
    valid = ~np.isnan(pts).any(axis=-1)
    count = valid.sum(axis=-1)
    two = count == 2
    order = np.argsort(~valid[two], axis=-1, kind="stable")[:, :2]
    seg = np.take_along_axis(pts[two], order[:, :, None], axis=1)
    length = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=-1).sum()
    four = count == 4
    if four.any():
        q = pts[four]
        like_a = ((a[four] + b[four] + c[four] + d[four]) > 0) == (a[four] > 0)
        # centre like corner a: the segments cut off corners b and d, else corners a and c
        l1 = np.where(like_a, np.linalg.norm(q[:, 0] - q[:, 1], axis=-1), np.linalg.norm(q[:, 0] - q[:, 3], axis=-1))
        l2 = np.where(like_a, np.linalg.norm(q[:, 3] - q[:, 2], axis=-1), np.linalg.norm(q[:, 1] - q[:, 2], axis=-1))
        length += (l1 + l2).sum()
    return float(length * h)


def perimeter(pos, l0, width=COLOUR_WIDTH):
    """Perimeter (m) of a 2D particle set: the 0.5 level line of :func:`colour_field`.

    Blurring smooths the particle-scale roughness (a lattice mode of
    wavelength l0 is damped by exp(-2 pi^2 width^2)) and shortens a curve of
    curvature kappa by ~ (s^2/2) int kappa^2 dl (a circle of radius R reads
    2 pi (R - s^2/(2R))): a bias that is constant while a drop keeps its
    area. Measured on synthetic sets in tests/test_stress.py.
    """
    pos = np.asarray(pos, dtype=np.float64)
    pos = pos[np.isfinite(pos).all(axis=1)]
    if len(pos) == 0:
        return 0.0
    c, h = colour_field(pos, l0, width)
    return contour_length(c, 0.5, h)


def period_means(t, values, t_ref, period):
    """The running one-period means of ``values`` (at times ``t``, s) that :func:`energy_growth` compares:
    mean over the frames with |t - c| <= T/2, at every frame time c >= t_ref + T/2 whose whole window
    lies inside the data (a relative slack of 1e-9 T on every bound)."""
    t = np.asarray(t, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    half = 0.5 * period
    slack = 1e-9 * period
    centres = t[(t >= t_ref + half - slack) & (t - half >= t[0] - slack) & (t + half <= t[-1] + slack)]
    return np.array([v[np.abs(t - c) <= half + slack].mean() for c in centres])


def energy_growth(t, energy, t_ref, period=None):
    """Relative growth of E after t_ref.

    Without ``period``: (max E over t >= t_ref - E(t_ref)) / E(t_ref).
    With ``period`` T: the same on the running mean of E over one period,
    E_T(c) = mean of E over the frames with |t - c| <= T/2, taken at every
    frame time c with its whole window inside the data and c >= t_ref + T/2;
    the first such window is the reference. An oscillating drop's measured E
    swings twice a period with the deformation (the colour-field perimeter
    reads more than the mode's surface energy at the extremes, docs/journal/stability.md
    11), so E itself compares a peak with a trough; the period mean compares
    like with like and still grows with any noise that grows. None when no
    (full window) data lie after t_ref.
    """
    t = np.asarray(t, dtype=np.float64)
    e = np.asarray(energy, dtype=np.float64)
    if period:
        means = period_means(t, e, t_ref, period)
        if len(means) == 0 or means[0] == 0:
            return None
        return float((means.max() - means[0]) / abs(means[0]))
    k = int(np.searchsorted(t, t_ref))
    if k >= len(t) or e[k] == 0:
        return None
    return float((e[k:].max() - e[k]) / abs(e[k]))


# ---------------------------------------------------------------------------- one case


def oscillation_period(sc):
    """Period (s) of the shape oscillation of a zero-gravity scene; None without one.

    * one circular drop: its Lamb mode-2 period (the initial mode);
    * one square-ish rectangle (aspect <= 2): the Lamb mode-4 period of the
      equal-area circle (a square's shape error is mode 4, 8, ...);
    * two circular drops: the mode-2 period of the merged drop (equal total area);
    * anything else (a thin filament): None.
    Lamb (1932): omega^2 = n (n^2 - 1) sigma / (rho R^3) in 2D,
    n (n - 1)(n + 2) sigma / (rho R^3) in 3D (equal-volume spheres).
    """
    from analysis.oscillation import lamb_period_2d, lamb_period_3d

    sigma, rho = sc.surface_tension.sigma, sc.material.density
    fl = sc.fluids
    if sc.dim == 3:
        if len(fl) == 1 and fl[0].shape == "circle":
            return lamb_period_3d(sigma, rho, fl[0].semi_axes[0], 2)
        return None
    if len(fl) == 1 and fl[0].shape == "circle":
        return lamb_period_2d(sigma, rho, fl[0].semi_axes[0], 2)
    if len(fl) == 1 and fl[0].shape == "rectangle":
        side = np.asarray(fl[0].hi) - np.asarray(fl[0].lo)
        if side.max() <= 2.0 * side.min():
            return lamb_period_2d(sigma, rho, math.sqrt(np.prod(side) / math.pi), 4)
    if len(fl) == 2 and all(f.shape == "circle" for f in fl):
        return lamb_period_2d(sigma, rho, math.hypot(fl[0].semi_axes[0], fl[1].semi_axes[0]), 2)
    return None


def reference_time(sc):
    """End of the "first period" of a zero-gravity scene (s), after which E must not grow.

    The :func:`oscillation_period`; for two circular drops approaching each
    other, their contact time (gap / closing speed) plus that period; 10 % of
    t_end where there is no period (a thin filament) or the drops do not
    approach.
    """
    period = oscillation_period(sc)
    fl = sc.fluids
    if period is not None and sc.dim == 2 and len(fl) == 2:
        c = [np.asarray(f.center, float) for f in fl]
        r = [f.semi_axes[0] for f in fl]
        u = [np.asarray(f.velocity if f.velocity is not None else np.zeros(len(c[0])), float) for f in fl]
        axis = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
        closing = float(np.dot(u[0] - u[1], axis))
        if closing <= 0:
            return 0.1 * sc.time.t_end
        gap = float(np.linalg.norm(c[1] - c[0])) - r[0] - r[1]
        return gap / closing + period
    return period if period is not None else 0.1 * sc.time.t_end


def frame_energy(fr, sc):
    """(t, E) at every frame: kinetic + sigma x :func:`perimeter` (J/m, 2D only; None in 3D)."""
    if sc.dim != 2:
        return None
    m = sc.material.density * sc.l0 ** sc.dim
    x = fr.position.values
    u = fr.velocity.values
    ke = 0.5 * m * np.nansum(u ** 2, axis=(1, 2))
    se = np.array([sc.surface_tension.sigma * perimeter(x[k], sc.l0) for k in range(len(x))])
    return fr.time.values, ke + se


def newest_output(path):
    """The run's file: ``path`` or, for a run that stopped, ``path.part``,
    whichever is newer (a failed run leaves an earlier complete file in place)."""
    found = [q for q in (Path(path), Path(str(path) + ".part")) if q.exists()]
    return max(found, key=lambda q: q.stat().st_mtime) if found else None


def evaluate(case, path, sc, rc, err, wall_s, max_steps=None):
    """The summary record of one finished (or failed) run."""
    import h5py
    from ..output import open_diagnostics, open_frames

    rec = dict.fromkeys(KEYS)
    rec.update(case=case, passed=False, steps=0, nan=False, wall_s=float(wall_s), reason="")
    p = newest_output(path)
    if p is None:
        rec["reason"] = f"no output (rc {rc}): {err.strip().splitlines()[-1] if err.strip() else ''}"
        return rec
    with h5py.File(p, "r") as f:
        status = str(f.attrs.get("status", ""))
        reason = str(f.attrs.get("reason", ""))
        l0_run = float(f.attrs.get("l0", sc.l0))
    if not math.isclose(l0_run, sc.l0, rel_tol=1e-9):
        # e.g. a --quick output evaluated as the full case
        rec["reason"] = f"{p} is a run at l0 = {l0_run:g}, not this version of the case (l0 = {sc.l0:g})"
        return rec
    d = open_diagnostics(p)
    t = d.time.values
    rec["steps"] = int(d.step.values[-1]) if len(t) else 0
    rec["t_end"] = float(t[-1]) if len(t) else 0.0
    ms = d.max_speed.values if "max_speed" in d else np.zeros(0)
    rec["max_speed"] = float(np.nanmax(ms)) if len(ms) and np.isfinite(ms).any() else None
    nan = bool(len(ms) and not np.isfinite(ms).all()) or any(w in reason.lower() for w in ("nan", " inf"))
    if len(t):
        pnd = d.pnd_interior_mean.values
        if "n_surface" in d:
            # a step whose every fluid particle is flagged surface has no interior mean (recorded as 0)
            pnd = pnd[d.n_fluid.values - d.n_surface.values > 0]
        rec["volume_change"] = volume_change(d.n_fluid.values, pnd)
    try:
        fr = open_frames(p)
    except KeyError as e:
        fr = None
        rec["reason"] = f"no frame: {e}"
    if fr is not None and len(fr.time):
        x = fr.position.values
        nan = nan or not (np.isfinite(x).all() and np.isfinite(fr.velocity.values).all())
        rec["escaped"] = escaped_over_frames(case, sc, fr.time.values, x)
        if energy_case(sc):
            te = frame_energy(fr, sc)
            if te is not None:
                nan = nan or not np.isfinite(te[1]).all()
                rec["energy_growth"] = energy_growth(*te, reference_time(sc), oscillation_period(sc))
    rec["nan"] = bool(nan)

    why = []
    if status != "complete" or rc:
        if status == "running":
            # the file was never closed: the process was killed (a hung run) or crashed hard
            why.append(f"run did not finish (file still marked running): {err.strip() or 'killed'}")
        else:
            why.append(f"run {status or 'failed'}: {reason or err.strip()}")
    else:
        reached = rec["t_end"] >= sc.time.t_end * (1 - 1e-9) or (max_steps is not None and rec["steps"] >= max_steps)
        if not reached:
            why.append(f"stopped at t = {rec['t_end']:.4g} s before t_end = {sc.time.t_end:.4g} s")
    if rec["nan"]:
        why.append("NaN/inf")
    if rec["escaped"] is None or rec["escaped"] > 0:
        why.append(f"escaped = {rec['escaped']}")
    vc = rec["volume_change"]
    if vc is None or not (abs(vc) < VOLUME_TOL):
        why.append(f"|volume_change| = {abs(vc) if vc is not None else math.nan:.3g} >= {VOLUME_TOL}")
    eg = rec["energy_growth"]
    if eg is not None and not (eg <= ENERGY_TOL):
        why.append(f"energy_growth = {eg:.3g} > {ENERGY_TOL}")
    rec["passed"] = not why
    rec["reason"] = "; ".join(why) if why else (rec["reason"] or "")
    return rec


def energy_case(sc):
    """Zero gravity with surface tension: the energy criterion applies."""
    return sc.gravity is None and sc.surface_tension is not None


def quick_overrides(case, scene):
    """The short version of a case: (overrides, max_steps).

    2x coarser l0 where the scene stays valid (not where the case says no; not where the
    coarser wall layers would leave the domain). Energy cases run to
    :func:`reference_time` + QUICK_AFTER x :func:`oscillation_period` (or
    QUICK_AFTER x t_ref without a period), so that the energy criterion
    applies, with frames every t_ref / 20 and dt_max lifted to t_ref / 100
    so that the capillary (or Courant, viscous) limit sets dt, as it does at
    full resolution (l0 = 5e-5 m, water: 8.3e-6 s < dt_max = 1e-5 s); the
    others run the first QUICK_STEPS steps of QUICK_TIME_FRACTION of t_end.
    """
    from ..scene import SceneError, load_scene

    sc = load_scene(scene)
    if energy_case(sc):
        t_ref = reference_time(sc)
        after = oscillation_period(sc) or t_ref
        over = {"time.t_end": min(sc.time.t_end, t_ref + QUICK_AFTER * after),
                "time.dt_max": max(sc.time.dt_max, t_ref / 100),
                "output.every": sc.output.every if 0 < sc.output.every < t_ref / 20 else t_ref / 20}
        max_steps = None
    else:
        over = {"time.t_end": sc.time.t_end * QUICK_TIME_FRACTION}
        max_steps = QUICK_STEPS
    if hard_case(case).coarsen:
        try:
            load_scene(scene, {**over, "l0": 2.0 * sc.l0})
            over["l0"] = 2.0 * sc.l0
        except SceneError:
            pass
    return over, max_steps


def case_setup(case, quick=False, max_steps=None, overrides=None):
    """(scene path, overrides, max_steps) of one case (``quick``: its short
    version; ``max_steps`` then caps only the cases without the energy criterion)."""
    scene = hard_case(case).scene
    over = dict(overrides or {})
    if quick:
        q, q_steps = quick_overrides(case, scene)
        over = {**q, **over}
        max_steps = None if q_steps is None else (max_steps or q_steps)
    return scene, over, max_steps


@dataclass(frozen=True)
class _Planned:
    """One case as it is run or evaluated: scene, overrides, step cap, the
    loaded scene and the run file."""

    scene: Path
    overrides: dict
    max_steps: int | None
    sc: object
    out: Path


def _plan(case, quick, max_steps, out_dir, overrides=None) -> _Planned:
    from ..scene import load_scene

    scene, over, max_steps = case_setup(case, quick, max_steps, overrides)
    return _Planned(scene, over, max_steps, load_scene(scene, over or None), Path(out_dir) / f"{case}.h5")


def run_case(case, np_=2, quick=False, max_steps=None, out_dir=OUT, overrides=None):
    """Run one hard case and evaluate it (see :func:`case_setup`)."""
    plan = _plan(case, quick, max_steps, out_dir, overrides)
    extra = ["--overwrite"] + (["--max-steps", str(plan.max_steps)] if plan.max_steps else [])
    t0 = time.perf_counter()
    rc, wall, err = run_scene(plan.scene, plan.out, np_, plan.overrides, extra=extra,
                              log=Path(out_dir) / f"{case}.log")
    return evaluate(case, plan.out, plan.sc, rc, err, time.perf_counter() - t0, plan.max_steps)


def evaluate_existing(case, quick=False, max_steps=None, out_dir=OUT):
    """The record of a run already in ``out_dir`` (criteria changed, or runs
    done case by case), with the wall time the run stored."""
    import h5py

    plan = _plan(case, quick, max_steps, out_dir)
    p = newest_output(plan.out)
    rc, err, wall = 1, "no output file", 0.0
    if p is not None:
        with h5py.File(p, "r") as f:
            complete = str(f.attrs.get("status", "")) == "complete"
            rc, err, wall = (0 if complete else 1), str(f.attrs.get("reason", "")), float(f.attrs.get("wall_s", 0.0))
    return evaluate(case, plan.out, plan.sc, rc, err, wall, plan.max_steps)


# ---------------------------------------------------------------------------- report


def _f(v, fmt):
    width = int(fmt.split(".")[0].rstrip("degf") or 0)
    return "-".rjust(width) if v is None else format(v, fmt)


def format_table(records):
    head = (f"{'case':32s} {'ok':>4s} {'steps':>6s} {'t_end':>9s} {'max_u':>8s} {'dV':>9s} {'dE':>9s} "
            f"{'esc':>5s} {'nan':>4s} {'wall s':>7s}  reason")
    lines = [head, "-" * len(head)]
    for r in records:
        lines.append(f"{r['case'][:32]:32s} {'yes' if r['passed'] else 'NO':>4s} {r['steps']:6d} "
                     f"{_f(r['t_end'], '9.4g')} {_f(r['max_speed'], '8.3g')} {_f(r['volume_change'], '9.2e')} "
                     f"{_f(r['energy_growth'], '9.2e')} {_f(r['escaped'], '5d')} {'yes' if r['nan'] else 'no':>4s} "
                     f"{r['wall_s']:7.1f}  {r['reason'][:110]}")
    return "\n".join(lines)


def run_dir(quick=False, max_steps=None):
    """Where runs and summary.json go: OUT for the full cases; the short
    versions (``--quick``, ``--max-steps``) in a subdirectory of their own, so
    that their records never merge into the full summary."""
    if quick:
        return OUT / "quick"
    return OUT if max_steps is None else OUT / f"max_steps_{max_steps}"


def main(argv=None):
    all_cases = cases()
    p = argparse.ArgumentParser(prog="python -m mpsmpi.harness.stress", description=__doc__.splitlines()[0])
    p.add_argument("--np", type=int, default=2, help="MPI ranks per run (default 2)")
    p.add_argument("--quick", action="store_true",
                   help=f"short versions: 2x coarser l0 (not {', '.join(c.name for c in PARTICULAR if not c.coarsen)}); "
                        f"zero-gravity cases their first period and {QUICK_AFTER:g} more, the others the first "
                        f"{QUICK_TIME_FRACTION:g} of t_end, at most {QUICK_STEPS} steps")
    p.add_argument("--max-steps", type=int, default=None,
                   help="stop every run after this many steps (with --quick: the cases without energy criterion)")
    p.add_argument("--only", nargs="+", metavar="CASE", help=f"cases to run (default all: {', '.join(all_cases)})")
    p.add_argument("--evaluate", action="store_true",
                   help=f"do not run: evaluate the runs already in {OUT} (with --quick: their short versions "
                        f"in {OUT / 'quick'})")
    args = p.parse_args(argv)
    if args.np < 1:
        p.error("--np must be >= 1")
    if args.max_steps is not None and args.max_steps < 1:
        p.error("--max-steps must be >= 1")
    names = args.only or all_cases
    unknown = [n for n in names if n not in all_cases]
    if unknown:
        p.error(f"unknown case(s) {', '.join(unknown)}; known: {', '.join(all_cases)}")
    out = run_dir(args.quick, args.max_steps)
    out.mkdir(parents=True, exist_ok=True)
    summary = out / "summary.json"
    old = json.loads(summary.read_text()) if summary.exists() and args.only else []
    records = [r for r in old if r["case"] not in names]
    for name in names:
        print(f"stress: {name} ...", flush=True)
        if args.evaluate:
            records.append(evaluate_existing(name, args.quick, args.max_steps, out_dir=out))
        else:
            records.append(run_case(name, args.np, args.quick, args.max_steps, out_dir=out))
        records.sort(key=lambda r: r["case"])
        # after every case, so that a long campaign stopped half-way keeps what it measured
        tmp = summary.with_suffix(".json.part")
        tmp.write_text(json.dumps(records, indent=1))
        tmp.replace(summary)
    print(format_table(records))
    n_ok = sum(r["passed"] for r in records)
    print(f"\n{len(records)} cases, {n_ok} passed, {len(records) - n_ok} failed -> {summary}"
          f"{' (quick)' if args.quick else ''}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
