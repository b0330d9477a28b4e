"""CSF surface tension (Model A): step-weight count, depth-corrected count,
curvature, normal, smoothing and the surface-tension acceleration.

Conventions are those of :mod:`mpsmpi.kernels` (``pos`` (n_local, d) in m,
CSR neighbour list over the owned particles, ``kind`` int8, ``mask`` a bool
array indexed by kind selecting which neighbours count). ``sel`` (bool,
length >= n_own) selects the owned particles a kernel works on (normally the
free-surface particles); unselected entries of ``out`` are set to 0.

Pipeline per step (all on the positions ``r*`` after the explicit step)::

    n_st   = step_number_density(...)          # count within re_st
    nrm    = surface_normal(...)               # outward unit normal
    h      = colour_depth(...)                 # depth below the surface (m)
    n_st2  = corrected_count(n_st, h, ...)     # count at the reference depth
    kappa  = curvature_calibrated(n_st2, ...)  # or curvature_nomura(...)
    kappa  = smooth_on_surface(...)            # optional (needs halo kappa)
    delta  = surface_delta(...)                # per-particle delta (1/m)
    csf_acceleration(kappa, nrm, sigma, rho, delta, ...)   # adds to out

:func:`surface_curvature` runs the pipeline; :func:`csf_constants` computes
the lattice constants once. **The neighbour list must have a radius of at
least** :func:`required_list_radius` ``= re_st + l0`` (the stencil points are
``l0`` away from the particle). Which neighbours count: by default fluid only
(``mask = [True, False, False]``): the liquid surface geometry is that of the
fluid; walls are handled by the wetting model.

Curvature sign: ``kappa > 0`` on a convex surface (droplet), ``< 0`` concave.
``kappa`` is the *total* curvature (1/R in 2D, 1/R1 + 1/R2 in 3D, i.e. 2/R on
a sphere), so the Laplace jump is ``sigma * kappa`` in both.

The curvature relations
-----------------------
Nomura et al. (2001) / SPEC (``curvature_nomura``): in 2D the liquid fraction
of the circle of radius re_st is read as an angle ``theta = pi n_st2/n0_st``;
the circle through the particle and the two points where the re_st circle
meets the surface has ``kappa = (2/re_st) cos(theta/2)``. 3D analogue: the
re_st sphere meets a sphere of radius R through the particle along a circle;
the chord from the particle to that circle has length re_st and makes the
angle alpha with the tangent plane, ``sin(alpha) = re_st/(2R)``. The liquid
solid angle is the cone of half-angle ``pi/2 - alpha`` about the inward
normal, ``Omega = 2 pi (1 - sin alpha)``; normalised by the flat value 2 pi,
``n_st2/n0_st = 1 - sin(alpha)``, hence ``kappa = 2/R = (4/re_st)(1 -
n_st2/n0_st)`` (mean curvature ``H = kappa/2``).

Both treat the count as if all neighbours sat *on* the re_st circle/sphere. The
neighbours fill the disc/ball, and a ring of radius r < re_st loses only the
angle ~ r kappa / 2, so the count deficit is a shell sum
``sum_s m_s [f(r_s, h, 0) - f(r_s, h, kappa)]`` (:func:`mpsmpi.lattice_sums.
shell_count`). Linearised, Nomura's relation gives ``dkappa/dn = -pi/(re_st
n0_st)`` = 0.060 l0 per count in 2D where the lattice needs 1/S_kappa = 0.110
(raw count at fixed depth) or 1/S_eff = 0.135 (after the depth correction
below): it returns 0.55 resp. 0.45 of the curvature (3D: 0.44), plus the
offset of the n0_st = 17 reference (below). ``curvature_calibrated`` inverts
the shell relation linearly instead: ``kappa = (n_ref - n_st2) / (S_eff l0)``
with the slope computed from the lattice.

The n_st -> n_st2 correction (depth correction)
-----------------------------------------------
``n_st`` grows by ~5 counts per l0 of depth below the surface, while a
curvature of 1/(20 l0) changes it by only ~0.45; particles below the outermost
layer (and, on a staircase, outermost particles sticking out) would therefore
dominate the curvature. Each surface particle's depth ``h`` below the surface
is estimated from a Gaussian colour function
``c_i = (1 + sum_j exp(-r_ij^2/(2 s^2))) / c0`` (``s = 0.8 l0``, cut at
re_st, c0 its interior lattice value): for a flat surface ``c = Phi(h/s)``
(Phi the normal CDF) for any orientation and nearly free of lattice aliasing,
so ``h = s Phi^-1(c)`` (an axis-aligned outermost layer gives h = l0/2). The
count is then moved to the reference depth ``h_ref = l0/2``:
``n_st2 = n_st - [N(h) - N(h_ref)]`` with ``N(h)`` the orientation-averaged
flat-surface count (shell model). The colour sees curvature too
(``h`` is underestimated by ``s^2 kappa / 2``), which reduces the slope to
``S_eff = S_kappa - S_h s^2/2``; this is included in ``S_eff``.

Reference value: an axis-aligned flat surface is a special case of the lattice
(its outermost row lies exactly on one line: 17 counts, ~0.5 above the
orientation average), while a surface of generic orientation (and every
curved one) sees the lattice at all angles. The reference for ``n_st2`` is
therefore measured once by running this very pipeline on lattice half-planes
of many orientations and offsets (:func:`csf_constants`). By default it is
kept per orientation (a table over the folded normal, ``anisotropic=True``):
a flat lattice surface of any orientation then reads zero curvature (SPEC:
"normalise by the flat-surface count"). With ``anisotropic=False`` a single
orientation-averaged value is used; circles are as accurate but the
axis-aligned flat surface reads -0.065/l0. The table encodes the initial
lattice; once the surface particles are disordered its +-0.05/l0 pattern is
no longer the right correction (see docs/journal/surface_tension.md).

Measured on static lattice droplets (tests/test_surface_kernels.py, centre on
a lattice point): mean kappa R = 1.018 / 0.964 / 1.009 at R/l0 = 10/20/40,
per-particle scatter 0.1/l0 (0.03/l0 after smoothing over re_st); flat
surfaces |kappa| < 0.006/l0; a circular hole -0.90 / -0.98.

Surface delta: ``delta = 1/l0`` over-counts the force by the number of
flagged particles per l0 of surface (1.0 for an axis-aligned lattice surface,
1.4 at 45 deg, ~1.24 on a lattice droplet). :func:`surface_delta` divides by
that local areal density so that the force per unit area is sigma*kappa.
"""
import math
from dataclasses import dataclass, replace

import numba as nb
import numpy as np

from mpsmpi import lattice_sums as ls
from mpsmpi.kernels import MASK_FLUID
from mpsmpi.kernels.curvature_fit import colour_pair, outward_unit, spread_from_points
from mpsmpi.kernels.operators import (coordinates, distance2, neighbour_count, offset_from, store_row,
                                      weight_cutoff2)


def required_list_radius(re_st, l0):
    """Neighbour-list radius (m, skin not included) needed by the CSF kernels:
    the normal stencil counts within re_st around points l0 away."""
    return re_st + l0


# ----------------------------------------------------------------------------
# counts and normal
# ----------------------------------------------------------------------------

def step_number_density(pos, kind, ptr, idx, re_st, mask, out):
    """n_st_i = #{masked j != i : |r_ij| < re_st} (dimensionless) for all owned i:
    the step-weight count is the operators' neighbour count."""
    neighbour_count(pos, kind, ptr, idx, re_st, mask, out)


@nb.njit(cache=True, inline="always")
def _stencil_pair(dx, dy, dz, base, l0, r2max, c0, c1, c2, c3, c4, c5, d):
    """The counts (c0 .. c5) at x_i -+ l0 e_a plus one neighbour at r_ij = (dx, dy, dz), |r_ij|^2 =
    base (m^2): it counts at a point within re_st (``r2max`` = re_st^2),
    |r_ij -+ l0 e_a|^2 = base -+ 2 l0 dx_a + l0^2."""
    if base - 2.0 * l0 * dx + l0 * l0 < r2max:
        c0 += 1.0
    if base + 2.0 * l0 * dx + l0 * l0 < r2max:
        c1 += 1.0
    if d > 1:
        if base - 2.0 * l0 * dy + l0 * l0 < r2max:
            c2 += 1.0
        if base + 2.0 * l0 * dy + l0 * l0 < r2max:
            c3 += 1.0
    if d > 2:
        if base - 2.0 * l0 * dz + l0 * l0 < r2max:
            c4 += 1.0
        if base + 2.0 * l0 * dz + l0 * l0 < r2max:
            c5 += 1.0
    return c0, c1, c2, c3, c4, c5


@nb.njit(cache=True, inline="always")
def _stencil_counts(pos, kind, ptr, idx, re_st, l0, mask, sel, out, d):
    r2max = re_st * re_st
    own = l0 * l0 < r2max
    for i in range(len(ptr) - 1):
        # counts in local scalars (integers in float64: any order gives the same bits), one
        # store per row instead of one per pair and axis
        c0 = c1 = c2 = c3 = c4 = c5 = 0.0
        if sel[i]:
            if own and mask[kind[i]]:
                c0 = c1 = c2 = c3 = c4 = c5 = 1.0
            x, y, z = coordinates(pos, i, d)
            for p in range(ptr[i], ptr[i + 1]):
                j = idx[p]
                if not mask[kind[j]]:
                    continue
                dx, dy, dz, base = offset_from(pos, j, x, y, z, d)
                c0, c1, c2, c3, c4, c5 = _stencil_pair(dx, dy, dz, base, l0, r2max, c0, c1, c2, c3, c4, c5, d)
        out[i, 0] = c0
        out[i, 1] = c1
        if d > 1:
            out[i, 2] = c2
            out[i, 3] = c3
        if d > 2:
            out[i, 4] = c4
            out[i, 5] = c5


@nb.njit(cache=True)
def stencil_counts(pos, kind, ptr, idx, re_st, l0, mask, sel, out):
    """Counts at the 2d points x_i +- l0 e_a: ``out[i, 2a]`` at +l0 e_a,
    ``out[i, 2a+1]`` at -l0 e_a. Every masked particle within re_st of the
    point counts, particle i included (it is l0 from each point).
    (Dimension as a literal, as in kernels/operators.py.)"""
    d = pos.shape[1]
    if d == 2:
        _stencil_counts(pos, kind, ptr, idx, re_st, l0, mask, sel, out, 2)
    elif d == 3:
        _stencil_counts(pos, kind, ptr, idx, re_st, l0, mask, sel, out, 3)
    else:
        _stencil_counts(pos, kind, ptr, idx, re_st, l0, mask, sel, out, d)


@nb.njit(cache=True)
def surface_normal(pos, kind, ptr, idx, re_st, l0, mask, sel, out):
    """Outward unit normal (dense -> sparse) from the central stencil
    ``n ∝ -(N(x+l0 e_a) - N(x-l0 e_a))_a``; zero where the stencil is flat."""
    d = pos.shape[1]
    n_own = len(ptr) - 1
    cnt = np.zeros((n_own, 2 * d))
    stencil_counts(pos, kind, ptr, idx, re_st, l0, mask, sel, cnt)
    for i in range(n_own):
        s = 0.0
        for a in range(d):
            g = -(cnt[i, 2 * a] - cnt[i, 2 * a + 1])
            out[i, a] = g
            s += g * g
        if s > 0.0:
            s = 1.0 / math.sqrt(s)
        for a in range(d):
            out[i, a] *= s


# ----------------------------------------------------------------------------
# depth and corrected count
# ----------------------------------------------------------------------------

@nb.njit(cache=True, inline="always")
def _phi_inv(c):
    """Inverse standard normal CDF by bisection (|x| <= 8)."""
    lo = -8.0
    hi = 8.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if 0.5 * (1.0 + math.erf(mid / math.sqrt(2.0))) < c:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@nb.njit(cache=True)
def colour_depth(pos, kind, ptr, idx, sigma_c, cutoff, c0, mask, sel, h_lo, h_hi, out):
    """Depth (m, positive inside the liquid) of each selected particle below the
    free surface: ``h = sigma_c Phi^-1(c_i)``, ``c_i = (1 + sum_j exp(-r^2/(2
    sigma_c^2)))/c0`` over masked j within ``cutoff``; clipped to [h_lo, h_hi]."""
    inv2s2 = 1.0 / (2.0 * sigma_c * sigma_c)
    c2 = cutoff * cutoff
    for i in range(len(ptr) - 1):
        if not sel[i]:
            out[i] = 0.0
            continue
        c = 1.0
        for p in range(ptr[i], ptr[i + 1]):
            j = idx[p]
            if not mask[kind[j]]:
                continue
            r2 = distance2(pos, i, j)
            if r2 < c2:
                c += math.exp(-r2 * inv2s2)
        c /= c0
        if c <= 1e-12:
            h = h_lo
        elif c >= 1.0 - 1e-12:
            h = h_hi
        else:
            h = sigma_c * _phi_inv(c)
        out[i] = min(max(h, h_lo), h_hi)


@nb.njit(cache=True)
def corrected_count(n_st, depth, l0, h_tab, n_tab, n_href, sel, out):
    """n_st2 = n_st - [N(h/l0) - N(h_ref)] (N tabulated on the uniform grid
    ``h_tab`` in l0 units, ``n_href`` = N(h_ref)); 0 for unselected."""
    m = len(h_tab)
    h0 = h_tab[0]
    dh = (h_tab[m - 1] - h0) / (m - 1)
    for i in range(len(out)):
        if not sel[i]:
            out[i] = 0.0
            continue
        x = (depth[i] / l0 - h0) / dh
        if x <= 0.0:
            v = n_tab[0]
        elif x >= m - 1:
            v = n_tab[m - 1]
        else:
            k = int(x)
            f = x - k
            v = (1.0 - f) * n_tab[k] + f * n_tab[k + 1]
        out[i] = n_st[i] - (v - n_href)


# ----------------------------------------------------------------------------
# curvature
# ----------------------------------------------------------------------------

@nb.njit(cache=True)
def curvature_calibrated(n_st2, normal, ref_dirs, ref_vals, ref_width, slope, l0, kmax, sel, out):
    """kappa = (n_ref - n_st2)/(slope l0), clipped to [-kmax, kmax] (1/m).

    ``n_ref`` is ``ref_vals[0]`` if it has one entry (isotropic). Otherwise it
    depends on the orientation of the outward ``normal`` relative to the
    lattice: the normal is folded into the fundamental region (absolute
    components sorted ascending) and ``ref_vals`` (tabulated at the folded
    unit vectors ``ref_dirs``) are averaged with Gaussian weights of angular
    width ``ref_width`` (rad). A zero normal uses the plain mean of ``ref_vals``.
    """
    d = normal.shape[1]
    m = len(ref_vals)
    mean = 0.0
    for k in range(m):
        mean += ref_vals[k]
    mean /= m
    f = np.empty(d)
    inv2w2 = 1.0 / (2.0 * ref_width * ref_width)
    for i in range(len(out)):
        if not sel[i]:
            out[i] = 0.0
            continue
        nref = mean
        if m > 1:
            s = 0.0
            for a in range(d):
                f[a] = abs(normal[i, a])
                s += f[a] * f[a]
            if s > 0.0:
                f.sort()
                ws = 0.0
                vs = 0.0
                for k in range(m):
                    dot = 0.0
                    for a in range(d):
                        dot += f[a] * ref_dirs[k, a]
                    dot = min(max(dot / math.sqrt(s), -1.0), 1.0)
                    th = math.acos(dot)
                    w = math.exp(-th * th * inv2w2)
                    ws += w
                    vs += w * ref_vals[k]
                if ws > 1e-300:
                    nref = vs / ws
        k = (nref - n_st2[i]) / (slope * l0)
        out[i] = min(max(k, -kmax), kmax)


@nb.njit(cache=True)
def curvature_nomura(n_st2, n0_st, re_st, d, sel, out):
    """SPEC/Nomura relation (1/m). 2D: kappa = (2/re_st) cos(pi n_st2/(2 n0_st))
    with theta clipped to [0, 2 pi]; 3D: kappa = (4/re_st)(1 - n_st2/n0_st)
    clipped to [-4/re_st, 4/re_st] (total curvature, 2/R on a sphere)."""
    for i in range(len(out)):
        if not sel[i]:
            out[i] = 0.0
            continue
        f = n_st2[i] / n0_st
        if d == 2:
            th = min(max(math.pi * f, 0.0), 2.0 * math.pi)
            out[i] = 2.0 / re_st * math.cos(0.5 * th)
        else:
            out[i] = 4.0 / re_st * min(max(1.0 - f, -1.0), 1.0)


@nb.njit(cache=True)
def smooth_on_surface(pos, ptr, idx, field, sel, radius, out):
    """Weighted average over selected particles within ``radius`` (i included):
    ``out_i = sum_j w_ij f_j / sum_j w_ij``, ``w = 1 - r/radius`` (w_ii = 1).
    ``field`` and ``sel`` must be valid for halo particles too (length n_local).
    The averaging of ``curvature_fit.spread_from_points`` with the selected
    particles as both the targets and the points."""
    spread_from_points(pos, ptr, idx, field, sel, sel, radius, out)


@nb.njit(cache=True)
def csf_acceleration(kappa, normal, sigma, rho, delta, sel, out):
    """Adds the CSF acceleration ``-sigma kappa delta_i n / rho`` (m/s^2) to
    ``out`` for selected particles. ``n`` is the *outward* unit normal, so a
    convex surface (kappa > 0) is pulled inward, as surface tension must (the
    SPEC's ``sigma kappa delta n`` is this force with n pointing into the
    liquid). ``delta`` (1/m, per particle): :func:`surface_delta`, or
    ``np.full(n, 1/l0)`` for the plain choice."""
    d = out.shape[1]
    for i in range(len(kappa)):
        if not sel[i]:
            continue
        c = sigma * delta[i] * kappa[i] / rho
        for a in range(d):
            out[i, a] -= c * normal[i, a]


# ----------------------------------------------------------------------------
# constants (once per run) and the pipeline
# ----------------------------------------------------------------------------

@dataclass(frozen=True)
class CSFConstants:
    """Dimensionless (l0 units) constants of the CSF pipeline."""
    d: int
    re_st: float            # step radius / l0
    n0_st: float            # axis-aligned flat-surface count (17 / 75)
    n_interior: float       # interior count (28 / 122)
    sigma_c: float          # Gaussian colour width / l0
    cutoff_c: float         # colour cut-off / l0 (= re_st)
    c0: float               # interior colour sum (self included)
    h_ref: float            # reference depth / l0 (axis-aligned outermost layer)
    h_tab: np.ndarray       # depth table (l0)
    n_tab: np.ndarray       # orientation-averaged flat count N(h)
    n_href: float           # N(h_ref), shell model
    slope_h: float          # dN/dh at h_ref (per l0)
    slope_k: float          # -dN/dkappa at h_ref (per 1/l0)
    slope_eff: float        # slope_k - slope_h sigma_c^2/2
    n_ref: float            # isotropic reference for n_st2 (calibrated mean or n_href)
    ref_dirs: np.ndarray    # (M, d) folded unit normals of the anisotropic table (M=1: isotropic)
    ref_vals: np.ndarray    # (M,) reference n_st2 per direction
    ref_width: float        # angular width (rad) of the table interpolation
    kmax: float             # |kappa| clip, 1/l0 (= 2(d-1)/re_st)
    beta: float             # surface threshold used in the calibration
    re_pnd: float           # PND radius / l0 used in the calibration


_CACHE = {}


def csf_constants(d, re_st=3.1, sigma_c=0.8, h_ref=0.5, beta=0.97, re_pnd=2.1,
                  calibrate=True, anisotropic=True):
    """Constants for the CSF pipeline (all lengths in l0). Cached.

    With ``calibrate`` the reference for ``n_st2`` is measured by running this
    very pipeline on lattice half-planes (surface = PND < beta n0 at re_pnd):
    2D: 31 orientations in [0, 45 deg] x 16 offsets along the normal; 3D: the
    directions of a 4000-point Fibonacci sphere inside the 1/48 fundamental
    region (0 <= n_x <= n_y <= n_z) x 4 offsets. ``n_ref`` is the mean over all
    (isotropic reference); with ``anisotropic`` the per-orientation means are
    kept as a table (``ref_dirs``, ``ref_vals``) so that a flat lattice surface
    of *any* orientation reads zero curvature. Without ``calibrate``
    ``n_ref = N(h_ref)`` from the shell model.
    """
    key = (d, re_st, sigma_c, h_ref, beta, re_pnd, calibrate, anisotropic)
    if key in _CACHE:
        return _CACHE[key]
    h_tab, n_tab = ls.count_depth_table(d, re_st)
    n_href = ls.shell_count(d, re_st, h_ref)
    s_h, s_k = ls.count_slopes(d, re_st, h_ref)
    s_eff = s_k - s_h * sigma_c ** 2 / 2.0
    base = CSFConstants(
        d=d, re_st=re_st, n0_st=float(ls.flat_surface_count(d, re_st)),
        n_interior=float(ls.interior_count(d, re_st)), sigma_c=sigma_c, cutoff_c=re_st,
        c0=ls.gaussian_colour_sum(d, sigma_c, re_st), h_ref=h_ref, h_tab=h_tab, n_tab=n_tab,
        n_href=n_href, slope_h=s_h, slope_k=s_k, slope_eff=s_eff, n_ref=n_href,
        ref_dirs=np.zeros((1, d)), ref_vals=np.array([n_href]), ref_width=1.0,
        kmax=2.0 * (d - 1) / re_st, beta=beta, re_pnd=re_pnd)
    if calibrate:
        dirs, means, counts = _calibrate(base)
        n_ref = float((means * counts).sum() / counts.sum())
        if anisotropic:
            width = np.radians(1.5) if d == 2 else np.radians(4.0)
            base = replace(base, n_ref=n_ref, ref_dirs=dirs, ref_vals=means, ref_width=width)
        else:
            base = replace(base, n_ref=n_ref, ref_vals=np.array([n_ref]))
    _CACHE[key] = base
    return base


def _halfspace(d, normal, t, lateral, depth):
    """Lattice points (unit spacing) with t - depth < x.n <= t and lateral extent."""
    L = int(np.ceil(lateral + depth)) + 2
    off = ls.lattice_offsets(d, L)
    s = off @ normal
    keep = (s <= t + 1e-12) & (s > t - depth)
    return off[keep]


def _directions(d):
    """Unit normals in the fundamental region, components ascending."""
    if d == 2:
        return np.array([[np.sin(a), np.cos(a)] for a in np.linspace(0.0, np.pi / 4, 31)])
    k = np.arange(4000) + 0.5
    z = 1.0 - 2.0 * k / 4000
    ph = np.pi * (1.0 + 5 ** 0.5) * k
    v = np.stack([np.sqrt(1 - z * z) * np.cos(ph), np.sqrt(1 - z * z) * np.sin(ph), z], axis=1)
    keep = (v[:, 0] >= 0) & (v[:, 0] <= v[:, 1]) & (v[:, 1] <= v[:, 2])
    return v[keep]


def _calibrate(c):
    """Per-direction mean n_st2 of surface particles on lattice half-planes."""
    from mpsmpi.free_surface import free_surface
    from mpsmpi.kernels.neighbours import build_neighbour_list
    from mpsmpi.kernels.operators import lattice_constants, number_density
    d = c.d
    n0_pnd = lattice_constants(d, c.re_pnd)[0]
    dirs = _directions(d)
    offsets = np.linspace(0.0, 1.0, 16 if d == 2 else 4, endpoint=False)
    lateral = 8.0 if d == 2 else 4.0
    window_depth = 3.5
    slab = window_depth + c.re_st + 2.5
    means = np.zeros(len(dirs))
    counts = np.zeros(len(dirs))
    for m, nrm in enumerate(dirs):
        if d == 2:
            tang = [np.array([-nrm[1], nrm[0]])]
        else:
            a = np.array([1.0, 0.0, 0.0]) if abs(nrm[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
            t1 = np.cross(nrm, a)
            t1 /= np.linalg.norm(t1)
            tang = [t1, np.cross(nrm, t1)]
        vals = []
        for t in offsets:
            pts = _halfspace(d, nrm, t, lateral + c.re_st + 2.0, slab)
            lat_ok = np.ones(len(pts), bool)
            for tv in tang:
                lat_ok &= np.abs(pts @ tv) < lateral
            win = lat_ok & (pts @ nrm > t - window_depth)
            # window particles first: they are the "owned" ones
            order = np.concatenate([np.nonzero(win)[0], np.nonzero(~win)[0]])
            pts = np.ascontiguousarray(pts[order])
            n_own = int(win.sum())
            kind = np.zeros(len(pts), np.int8)
            ptr, idx = build_neighbour_list(pts, np.arange(len(pts)), n_own, c.re_st + 1.0 + 1e-9)
            pnd = np.zeros(n_own)
            number_density(pts, kind, ptr, idx, c.re_pnd, MASK_FLUID, pnd)
            surf = free_surface(pnd, n0_pnd, c.beta)
            if surf.any():
                out = surface_curvature(pts, kind, ptr, idx, surf, 1.0, c, model="raw-n_st2")
                vals.append(out["n_st2"][surf])
        v = np.concatenate(vals)
        means[m] = v.mean()
        counts[m] = len(v)
    return dirs, means, counts


def surface_curvature(pos, kind, ptr, idx, surface, l0, consts, mask=MASK_FLUID,
                      model="calibrated", smooth_radius=0.0, delta_width=1.2):
    """Run the CSF pipeline for the owned particles flagged in ``surface``.

    Returns a dict of arrays over the owned particles: ``n_st`` (count),
    ``normal`` (outward unit, (n_own, d)), ``depth`` (m), ``n_st2``,
    ``kappa`` (1/m; 0 off the surface), ``delta`` (1/m, :func:`surface_delta`
    with width ``delta_width`` l0). ``model``: "calibrated" (default,
    shell-model slope and calibrated reference), "nomura" (SPEC relation with
    n0_st = ``consts.n0_st``), or "raw-n_st2" (no curvature, for calibration).
    ``surface`` covers the owned particles or all local ones; halo entries
    (needed by ``delta`` and by smoothing) count as not surface when only the
    owned part is given. ``smooth_radius`` (m) > 0 averages kappa over surface
    neighbours; across ranks that needs the halo kappa, so here it is exact on
    one rank only (the lead's driver should exchange kappa and call
    :func:`smooth_on_surface` itself).
    """
    n_own = len(ptr) - 1
    sel = _local_selection(pos, surface)
    c = consts
    n_st = np.zeros(n_own)
    step_number_density(pos, kind, ptr, idx, c.re_st * l0, mask, n_st)
    normal = _count_normal(pos, kind, ptr, idx, sel, l0, c, mask)
    depth = np.zeros(n_own)
    colour_depth(pos, kind, ptr, idx, c.sigma_c * l0, c.cutoff_c * l0, c.c0, mask, sel,
                 c.h_tab[0] * l0, c.h_tab[-1] * l0, depth)
    n_st2 = np.zeros(n_own)
    corrected_count(n_st, depth, l0, c.h_tab, c.n_tab, c.n_href, sel, n_st2)
    kappa = np.zeros(n_own)
    if model == "calibrated":
        curvature_calibrated(n_st2, normal, c.ref_dirs, c.ref_vals, c.ref_width, c.slope_eff, l0,
                             c.kmax / l0, sel, kappa)
    elif model == "nomura":
        curvature_nomura(n_st2, c.n0_st, c.re_st * l0, pos.shape[1], sel, kappa)
    elif model != "raw-n_st2":
        raise ValueError(f"unknown curvature model {model!r}")
    if smooth_radius > 0.0:
        kfull = np.zeros(len(pos))
        kfull[:n_own] = kappa
        ks = np.zeros(n_own)
        smooth_on_surface(pos, ptr, idx, kfull, sel, smooth_radius, ks)
        kappa = ks
    delta = _delta(pos, ptr, idx, normal, sel, l0, c, delta_width) if model != "raw-n_st2" else np.zeros(n_own)
    return {"n_st": n_st, "normal": normal, "depth": depth, "n_st2": n_st2, "kappa": kappa,
            "delta": delta}


def surface_normal_delta(pos, kind, ptr, idx, surface, l0, consts, mask=MASK_FLUID, delta_width=1.2):
    """The part of :func:`surface_curvature` an estimator that fits its own
    curvature reads: ``normal`` (the count stencil's, outward unit) and
    ``delta`` (1/m), the same arrays as there, without the counts, depth and
    count curvature it would discard (at 1.3e3 particles those were a
    quarter of the step outside the pressure solve)."""
    sel = _local_selection(pos, surface)
    normal = _count_normal(pos, kind, ptr, idx, sel, l0, consts, mask)
    return {"normal": normal, "delta": _delta(pos, ptr, idx, normal, sel, l0, consts, delta_width)}


def surface_delta_colour(pos, kind, ptr, idx, surface, l0, consts, mask=MASK_FLUID, delta_width=1.2):
    """(delta, colour): :func:`surface_normal_delta`'s ``delta`` (1/m) and the colour-gradient normal of
    ``curvature_fit.colour_normal`` within re_st (outward unit, (n_own, d)), the two arrays a fitting
    estimator reads, in one pass over the surface rows (:func:`normals_and_delta`): the same bits as the
    three kernels (count normal, delta, colour normal) one after the other, the rows walked once for
    the counts and the colour gradient and once for the delta instead of three times, without the count
    normal's array and its counts' (at 1.3e3 particles the three calls and their glue were 0.3 of the
    pressure solve; docs/journal/performance.md, session s24-small)."""
    sel = _local_selection(pos, surface)
    n_own = len(ptr) - 1
    delta = np.zeros(n_own)
    colour = np.zeros((n_own, pos.shape[1]))
    normals_and_delta(pos, kind, ptr, idx, consts.re_st * l0, l0, mask, sel, delta_width * l0,
                      required_list_radius(consts.re_st * l0, l0), delta, colour)
    return delta, colour


def _local_selection(pos, surface):
    """``surface`` over every local particle (halo entries not given count as not surface)."""
    sel = np.zeros(len(pos), np.bool_)
    m = min(len(surface), len(pos))
    sel[:m] = surface[:m]
    return sel


def _count_normal(pos, kind, ptr, idx, sel, l0, c, mask):
    normal = np.zeros((len(ptr) - 1, pos.shape[1]))
    surface_normal(pos, kind, ptr, idx, c.re_st * l0, l0, mask, sel, normal)
    return normal


def _delta(pos, ptr, idx, normal, sel, l0, c, delta_width):
    delta = np.zeros(len(ptr) - 1)
    surface_delta(pos, ptr, idx, normal, sel, l0, delta_width * l0, required_list_radius(c.re_st * l0, l0), delta)
    return delta


@nb.njit(cache=True)
def surface_delta(pos, ptr, idx, normal, sel, l0, s, cutoff, out):
    """Per-particle surface delta (1/m) that makes the CSF force integrate to
    sigma*kappa per unit area whatever the number of particles the surface
    test flags: ``delta_i = 1/(l0 eta_i)`` with ``eta_i`` the number of
    flagged particles per l0^(d-1) of surface near i,

        eta_i = l0^(d-1) sum_{j flagged, r_ij < cutoff, j = i incl.} G(t_ij)

    where t_ij is the distance tangential to n_i and G a normalised Gaussian
    of width s in the d-1 tangential directions. ``sel`` must cover the halo.
    (delta = 1/l0 is the plain choice; on lattice droplets the test flags
    ~1.2 particles per l0 of perimeter, varying with the surface orientation.)
    """
    d = pos.shape[1]
    norm = _gaussian_norm(l0, s, d)
    if d == 2:
        _surface_delta(pos, ptr, idx, normal, sel, l0, s, cutoff, norm, out, 2)
    elif d == 3:
        _surface_delta(pos, ptr, idx, normal, sel, l0, s, cutoff, norm, out, 3)
    else:
        _surface_delta(pos, ptr, idx, normal, sel, l0, s, cutoff, norm, out, d)


@nb.njit(cache=True)
def _gaussian_norm(l0, s, d):
    """l0^(d-1) times the normalisation of a Gaussian of width s (m) in d-1 dimensions (dimensionless;
    the powers of the run-time d, as both delta kernels take them)."""
    return l0 ** (d - 1) / ((2.0 * math.pi) ** (0.5 * (d - 1)) * s ** (d - 1))


@nb.njit(cache=True, inline="always")
def _row_delta(pos, ptr, idx, sel, i, x, y, z, n0, n1, n2, l0, c2, inv2s2, norm, d):
    """delta_i = 1 / (l0 eta_i) of :func:`surface_delta` for the particle i at (x, y, z) with the unit
    normal (n0, n1, n2): eta_i / (l0^(d-1) norm) = 1 + sum_{j flagged, r_ij^2 < c2} exp(-t_ij^2 inv2s2),
    t_ij the distance tangential to the normal."""
    acc = 1.0
    for p in range(ptr[i], ptr[i + 1]):
        j = idx[p]
        if not sel[j]:
            continue
        dx, dy, dz, r2 = offset_from(pos, j, x, y, z, d)
        dn = dx * n0
        if d > 1:
            dn += dy * n1
        if d > 2:
            dn += dz * n2
        if r2 >= c2:
            continue
        t2 = r2 - dn * dn
        acc += math.exp(-t2 * inv2s2)
    return 1.0 / (l0 * acc * norm)


@nb.njit(cache=True, inline="always")
def _surface_delta(pos, ptr, idx, normal, sel, l0, s, cutoff, norm, out, d):
    c2 = cutoff * cutoff
    inv2s2 = 1.0 / (2.0 * s * s)
    for i in range(len(ptr) - 1):
        if not sel[i]:
            out[i] = 0.0
            continue
        x, y, z = coordinates(pos, i, d)
        n1 = normal[i, 1] if d > 1 else 0.0
        n2 = normal[i, 2] if d > 2 else 0.0
        out[i] = _row_delta(pos, ptr, idx, sel, i, x, y, z, normal[i, 0], n1, n2, l0, c2, inv2s2, norm, d)


@nb.njit(cache=True, inline="always")
def _normals_and_delta(pos, kind, ptr, idx, re_st, l0, mask, sel, s, cutoff, norm, delta, colour, d):
    r2max = re_st * re_st
    own = l0 * l0 < r2max
    c2 = cutoff * cutoff
    inv2s2 = 1.0 / (2.0 * s * s)
    cut2 = weight_cutoff2(re_st)
    for i in range(len(ptr) - 1):
        if not sel[i]:
            delta[i] = 0.0
            store_row(colour, i, 0.0, 0.0, 0.0)
            continue
        x, y, z = coordinates(pos, i, d)
        # the stencil counts (``_stencil_counts``) and the colour gradient (``_colour_normal``), each
        # summed in its own scalars in list order as there
        c0 = c1 = c2_ = c3 = c4 = c5 = 0.0
        if own and mask[kind[i]]:
            c0 = c1 = c2_ = c3 = c4 = c5 = 1.0
        g0 = g1 = g2 = 0.0
        for p in range(ptr[i], ptr[i + 1]):
            j = idx[p]
            if not mask[kind[j]]:
                continue
            dx, dy, dz, base = offset_from(pos, j, x, y, z, d)
            c0, c1, c2_, c3, c4, c5 = _stencil_pair(dx, dy, dz, base, l0, r2max, c0, c1, c2_, c3, c4, c5, d)
            g0, g1, g2 = colour_pair(dx, dy, dz, base, re_st, cut2, g0, g1, g2, d)
        # the count normal n = -(N(x + l0 e_a) - N(x - l0 e_a))_a / |.| (``surface_normal``)
        n0, n1, n2 = outward_unit(c0 - c1, c2_ - c3, c4 - c5, d)
        # the delta over the flagged neighbours in the count normal's frame (``surface_delta``)
        delta[i] = _row_delta(pos, ptr, idx, sel, i, x, y, z, n0, n1, n2, l0, c2, inv2s2, norm, d)
        # the colour normal n = -g/|g| (``_colour_normal``)
        g0, g1, g2 = outward_unit(g0, g1, g2, d)
        store_row(colour, i, g0, g1, g2)


@nb.njit(cache=True)
def normals_and_delta(pos, kind, ptr, idx, re_st, l0, mask, sel, s, cutoff, delta, colour):
    """Per selected owned row i, from one walk of its list for the masked neighbours and one for the
    flagged ones (``sel`` covers the halo):

    * the count normal of :func:`surface_normal`, n_c = -(N(x_i + l0 e_a) - N(x_i - l0 e_a))_a / |.|,
      N the masked particles within re_st (m) of the stencil point (kept in registers, not returned);
    * ``delta`` (1/m), :func:`surface_delta` in the frame of n_c: 1 / (l0 eta_i),
      eta_i = l0^(d-1) sum_{j flagged, r_ij < cutoff, j = i incl.} G_s(t_ij), G_s the normalised
      Gaussian of width s (m) in the d-1 tangential directions;
    * ``colour`` (outward unit, (n_own, d)), ``curvature_fit.colour_normal`` within re_st:
      n_i = -g_i/|g_i|, g_i = sum_j w(r_ij) r_ij/r_ij, w = re_st/r - 1 (MPS weight).

    Each sum in the operations and order of those kernels: the same bits (tests/test_surface_kernels.py).
    Unselected rows get 0. (Dimension as a literal, as in kernels/operators.py.)"""
    d = pos.shape[1]
    norm = _gaussian_norm(l0, s, d)
    if d == 2:
        _normals_and_delta(pos, kind, ptr, idx, re_st, l0, mask, sel, s, cutoff, norm, delta, colour, 2)
    elif d == 3:
        _normals_and_delta(pos, kind, ptr, idx, re_st, l0, mask, sel, s, cutoff, norm, delta, colour, 3)
    else:
        _normals_and_delta(pos, kind, ptr, idx, re_st, l0, mask, sel, s, cutoff, norm, delta, colour, d)
