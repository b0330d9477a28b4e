"""Surface-tension kernels: lattice sums, CSF curvature/normal, potential force.

Static lattice geometries only (no time stepping). Measured numbers are printed
(run with ``-s``) and recorded in docs/journal/surface_tension.md.
"""
import math

import numpy as np
import pytest

from mpsmpi import lattice_sums as ls
from mpsmpi.free_surface import free_surface
from mpsmpi.kernels import csf
from mpsmpi.kernels import potential as pot
from mpsmpi.kernels.neighbours import build_neighbour_list
from mpsmpi.kernels.operators import lattice_constants, number_density

L0 = 1.0e-3          # m
SIGMA = 0.0728       # N/m
BETA = 0.97
FLUID = np.array([True, False, False])


# ----------------------------------------------------------------------------
# geometry helpers
# ----------------------------------------------------------------------------

def grid(d, reach):
    return ls.lattice_offsets(d, reach)


def disc(R, d=2, centre=None):
    """Lattice points (unit spacing) within R of ``centre``; returns (pts*L0, centre*L0)."""
    c = np.zeros(d) if centre is None else np.asarray(centre, float)
    p = grid(d, int(R) + 3)
    return p[np.linalg.norm(p - c, axis=1) <= R] * L0, c * L0


def hole(R, half):
    """Square block of half-width ``half`` with a disc-shaped hole of radius R."""
    p = grid(2, half)
    return p[np.linalg.norm(p, axis=1) > R] * L0


def half_plane(angle_deg, lateral=16, depth=12, offset=0.3):
    """Lattice points below a line through ~0 with outward normal at angle_deg
    from +y; returns (pts*L0, normal, tangent)."""
    a = np.radians(angle_deg)
    n = np.array([np.sin(a), np.cos(a)])
    t = np.array([n[1], -n[0]])
    p = grid(2, lateral + depth + 2)
    keep = (p @ n <= offset) & (p @ n > offset - depth) & (np.abs(p @ t) < lateral)
    return p[keep] * L0, n, t


def setup(p, list_radius=None):
    n = len(p)
    kind = np.zeros(n, np.int8)
    r = csf.required_list_radius(3.1 * L0, L0) if list_radius is None else list_radius
    ptr, idx = build_neighbour_list(p, np.arange(n), n, r * (1 + 1e-9))
    d = p.shape[1]
    pnd = np.zeros(n)
    number_density(p, kind, ptr, idx, 2.1 * L0, FLUID, pnd)
    surf = free_surface(pnd, lattice_constants(d, 2.1)[0], BETA)
    return kind, ptr, idx, surf


@pytest.fixture(scope="module")
def c2():
    return csf.csf_constants(2)


# ----------------------------------------------------------------------------
# lattice sums
# ----------------------------------------------------------------------------

def test_step_counts():
    assert ls.interior_count(2, 3.1) == 28
    assert ls.flat_surface_count(2, 3.1) == 17
    assert ls.interior_count(3, 3.1) == 122
    assert ls.flat_surface_count(3, 3.1) == 75


def test_shell_model_limits():
    # deep inside: all neighbours; on a flat surface generic orientations average
    assert ls.shell_count(2, 3.1, 10.0) == pytest.approx(28)
    assert ls.shell_count(3, 3.1, 10.0) == pytest.approx(122)
    assert ls.shell_count(2, 3.1, 0.0) == pytest.approx(14.0)   # exactly half
    dh, dk = ls.count_slopes(2, 3.1, 0.5)
    assert dh > 0 and dk > 0


def test_potential_shape():
    rs = 3.1
    r = np.linspace(0.01, 4.0, 40001)
    v = ls.potential_phi(r, 1.0, rs)
    assert r[np.argmin(v)] == pytest.approx(1.0, abs=1e-3)
    assert ls.potential_dphi(1.0, 1.0, rs) == 0.0
    assert ls.potential_phi(1.0, 1.0, rs) == pytest.approx(-(rs - 1) ** 3 / 6)
    # derivative matches finite differences, zero beyond rs
    fd = np.gradient(v, r)
    assert np.allclose(fd[1:-1], ls.potential_dphi(r, 1.0, rs)[1:-1], atol=1e-3)
    assert ls.potential_phi(3.2, 1.0, rs) == 0.0


@pytest.mark.parametrize("d,rs,expect", [(2, 3.1, 0.2062), (2, 3.2, 0.1663), (3, 3.1, 0.0756)])
def test_potential_coefficient(d, rs, expect):
    C = ls.potential_coefficient(1.0, 1.0, rs, d)
    print(f"\nC(d={d}, rs={rs} l0) = {C:.5f} sigma/l0^{4 - d}")
    assert C == pytest.approx(expect, rel=5e-4)          # SPEC values, 3-4 digits
    # C = 2 sigma / (S' l0^(4-d)): sigma/l0^2 in 2D, sigma/l0 in 3D
    C2 = ls.potential_coefficient(1.0, 2.0, 2.0 * rs, d)
    assert C2 == pytest.approx(C * 2.0 ** (d - 4))


# ----------------------------------------------------------------------------
# CSF
# ----------------------------------------------------------------------------

def _curv(p, cst, **kw):
    kind, ptr, idx, surf = setup(p)
    return surf, csf.surface_curvature(p, kind, ptr, idx, surf, L0, cst, **kw)


def test_flat_surface_count_in_kernel(c2):
    p, n, t = half_plane(0.0)
    surf, out = _curv(p, c2)
    top = surf & (np.abs(p @ t) < 8 * L0) & (p @ n > -0.5 * L0)
    assert np.all(out["n_st"][top] == 17)


@pytest.mark.parametrize("R", [10, 20, 40])
def test_droplet_curvature(R, c2):
    p, c = disc(R)
    surf, out = _curv(p, c2)
    k = out["kappa"][surf] * L0
    err = k.mean() * R - 1.0
    _, sm = _curv(p, c2, smooth_radius=3.1 * L0)
    ks = sm["kappa"][surf] * L0
    _, nom = _curv(p, c2, model="nomura")
    kn = nom["kappa"][surf] * L0
    # the study's variant: raw n_st, n0_st = 17, SPEC relation
    raw = 2 / 3.1 * np.cos(np.pi * out["n_st"][surf] / 17 / 2)
    print(f"\nR/l0={R}: surface particles {surf.sum()}, mean kappa R = {k.mean() * R:.3f} "
          f"(error {100 * err:+.1f}%), per-particle std {k.std():.3f}/l0; smoothed {ks.mean() * R:.3f} "
          f"(std {ks.std():.3f}/l0); SPEC relation on n_st2 {kn.mean() * R:.3f}; raw n_st + SPEC "
          f"relation {raw.mean() * R:.3f}")
    assert abs(err) < 0.10
    assert ks.std() < 0.5 * k.std()


def test_droplet_curvature_offsets(c2):
    """Same droplet, centre not on a lattice point: the error stays small."""
    for R in (10, 20, 40):
        errs = []
        for off in [(0.5, 0.0), (0.3, 0.7), (0.5, 0.5)]:
            p, c = disc(R, centre=off)
            surf, out = _curv(p, c2)
            errs.append(out["kappa"][surf].mean() * L0 * R - 1.0)
        print(f"\nR/l0={R}: errors with off-lattice centres " + ", ".join(f"{100 * e:+.1f}%" for e in errs))
        assert max(abs(e) for e in errs) < 0.15


@pytest.mark.parametrize("angle", [0.0, 10.0, 22.5, 30.0, 45.0])
def test_flat_surface_curvature(angle, c2):
    p, n, t = half_plane(angle)
    surf, out = _curv(p, c2)
    win = surf & (np.abs(p @ t) < 9 * L0) & (p @ n > -5 * L0)
    k = out["kappa"][win] * L0
    dot = out["normal"][win] @ n
    print(f"\nflat surface at {angle} deg: mean kappa {k.mean():+.4f}/l0 (std {k.std():.3f}), "
          f"normal . n = {dot.mean():.4f}")
    assert abs(k.mean()) < 0.05
    assert dot.mean() > 0.95


def test_isotropic_reference_axis_bias():
    """Without the orientation table the axis-aligned surface reads concave
    (documents why the anisotropic reference is the default)."""
    ci = csf.csf_constants(2, anisotropic=False)
    p, n, t = half_plane(0.0)
    surf, out = _curv(p, ci)
    win = surf & (np.abs(p @ t) < 9 * L0)
    print(f"\nisotropic n_ref={ci.n_ref:.3f}: axis-aligned flat surface kappa {out['kappa'][win].mean() * L0:+.4f}/l0")
    assert out["kappa"][win].mean() < 0


def test_droplet_normals(c2):
    for R in (10, 20):
        p, c = disc(R, centre=(0.3, 0.7))
        surf, out = _curv(p, c2)
        rad = p[surf] - c
        rad /= np.linalg.norm(rad, axis=1)[:, None]
        dot = (out["normal"][surf] * rad).sum(axis=1)
        print(f"\nR/l0={R}: normal . radial = {dot.mean():.4f} (min {dot.min():.3f})")
        assert dot.mean() > 0.9
        assert np.allclose(np.linalg.norm(out["normal"][surf], axis=1), 1.0)


@pytest.mark.parametrize("R", [10, 20])
def test_concave_hole(R, c2):
    p = hole(R, R + 14)
    surf, out = _curv(p, c2)
    r = np.linalg.norm(p, axis=1) / L0
    rim = surf & (r < R + 5)
    k = out["kappa"][rim] * L0
    inward = -p[rim] / np.linalg.norm(p[rim], axis=1)[:, None]   # towards the hole = outward of the liquid
    dot = (out["normal"][rim] * inward).sum(axis=1)
    print(f"\nhole R/l0={R}: mean kappa R = {k.mean() * R:.3f} (expect -1), normal . n = {dot.mean():.4f}")
    assert k.mean() < 0
    assert abs(k.mean() * R + 1) < 0.15
    assert dot.mean() > 0.9


def test_csf_acceleration_laplace(c2):
    """The CSF acceleration points inward and, integrated radially
    (p(0) = sum_i -rho a_i.r_hat l0^2/(2 pi r_i)), gives the Laplace jump
    sigma/R with the per-particle delta; delta = 1/l0 overshoots by the number
    of flagged particles per l0 of perimeter (~1.2)."""
    rho = 1000.0
    for R in (10, 20, 40):
        p, c = disc(R, centre=(0.3, 0.7))
        surf, out = _curv(p, c2, smooth_radius=3.1 * L0)
        rr = np.linalg.norm(p - c, axis=1)
        rad = (p - c) / np.maximum(rr, 1e-30)[:, None]
        res = []
        for delta in (out["delta"], np.full(len(p), 1.0 / L0)):
            acc = np.zeros_like(p)
            csf.csf_acceleration(out["kappa"], out["normal"], SIGMA, rho, delta, surf, acc)
            assert np.all(acc[~surf] == 0)
            ar = (acc * rad).sum(axis=1)
            assert ar[surf].mean() < 0
            res.append(-(rho * ar[surf] * L0 ** 2 / (2 * np.pi * rr[surf])).sum() / (SIGMA / (R * L0)))
        print(f"\nR/l0={R}: CSF pressure jump / (sigma/R) = {res[0]:.3f} with surface_delta, "
              f"{res[1]:.3f} with delta = 1/l0")
        # compounds the curvature error (<10%) and the delta normalisation (~5%)
        assert res[0] == pytest.approx(1.0, abs=0.15)


def test_halo_layout_independent(c2):
    """Owned particles with a halo give the same n_st, normal, depth and kappa
    as a single-rank run (kernels only read neighbours through the list)."""
    p, c = disc(14, centre=(0.3, 0.7))
    kind, ptr, idx, surf = setup(p)
    full = csf.surface_curvature(p, kind, ptr, idx, surf, L0, c2)
    own = p[:, 0] < 0.0
    order = np.concatenate([np.nonzero(own)[0], np.nonzero(~own)[0]])
    q = np.ascontiguousarray(p[order])
    n_own = int(own.sum())
    ptr2, idx2 = build_neighbour_list(q, order, n_own, csf.required_list_radius(3.1 * L0, L0) * (1 + 1e-9))
    part = csf.surface_curvature(q, kind[order], ptr2, idx2, surf[order][:n_own], L0, c2)
    for key in ("n_st", "depth", "kappa"):   # (delta needs the halo surface flag)
        assert np.allclose(part[key], full[key][order][:n_own], atol=1e-12)
    assert np.allclose(part["normal"], full["normal"][order][:n_own], atol=1e-12)


@pytest.mark.parametrize("d", [2, 3])
def test_fused_normals_and_delta_equal_the_separate_kernels(d):
    # the fitting estimators' one pass (csf.surface_delta_colour): the same bits as the count normal,
    # the delta in its frame and the colour normal one after the other, on a disordered drop with a
    # wall row (counted by the mask of wetting scenes), a coincident pair and a halo
    from mpsmpi.kernels.curvature_fit import colour_normal

    rng = np.random.default_rng(11 + d)
    g = grid(d, 9)
    inside = np.linalg.norm(g, axis=1) < (7 if d == 2 else 5)
    p = (g[inside] + rng.uniform(-0.2, 0.2, (int(inside.sum()), d))) * L0
    wall = np.zeros((17, d))
    wall[:, 0] = np.arange(-8, 9)
    wall[:, 1] = -8.0 if d == 2 else -6.0
    p = np.vstack([p, p[:1], wall * L0])
    n = len(p)
    kind = np.zeros(n, np.int8)
    kind[-17:] = 1
    n_own = n - 30                      # the last 30 (the wall row among them) as a halo
    cst = csf.csf_constants(d, calibrate=False)
    ptr, idx = build_neighbour_list(p, np.arange(n), n_own, csf.required_list_radius(3.1 * L0, L0) * 1.1)
    pnd = np.zeros(n_own)
    number_density(p, kind, ptr, idx, 2.1 * L0, FLUID, pnd)
    surf = np.zeros(n, bool)
    surf[:n_own] = free_surface(pnd, lattice_constants(d, 2.1)[0], BETA)
    surf[n_own:] = rng.uniform(size=30) < 0.5
    for mask in (FLUID, np.array([True, True, False])):
        sep = csf.surface_normal_delta(p, kind, ptr, idx, surf, L0, cst, mask=mask)
        colour = np.full((n_own, d), 5.0)
        colour_normal(p, kind, ptr, idx, cst.re_st * L0, mask, surf[:n_own], colour)
        delta, colour2 = csf.surface_delta_colour(p, kind, ptr, idx, surf, L0, cst, mask=mask)
        assert np.array_equal(delta, sep["delta"]) and np.array_equal(colour2, colour)
        assert np.all(delta[surf[:n_own]] > 0) and np.all(delta[~surf[:n_own]] == 0)
        assert np.all(np.abs(np.linalg.norm(colour2[surf[:n_own]], axis=1) - 1) < 1e-12)


def test_sphere_curvature_3d():
    c3 = csf.csf_constants(3)
    for R in (6, 10):
        p, c = disc(R, d=3, centre=(0.3, 0.1, 0.6))
        surf, out = _curv(p, c3)
        k = out["kappa"][surf] * L0
        rad = p[surf] - c
        rad /= np.linalg.norm(rad, axis=1)[:, None]
        dot = (out["normal"][surf] * rad).sum(axis=1)
        print(f"\nsphere R/l0={R}: total curvature kappa R/2 = {k.mean() * R / 2:.3f}, "
              f"std {k.std():.3f}/l0, normal . radial {dot.mean():.4f}")
        assert abs(k.mean() * R / 2 - 1) < 0.1
        assert dot.mean() > 0.9


# ----------------------------------------------------------------------------
# potential force
# ----------------------------------------------------------------------------

RS = 3.1 * L0


def _forces(p, coef, kind=None):
    n = len(p)
    kind = np.zeros(n, np.int8) if kind is None else kind
    ptr, idx = build_neighbour_list(p, np.arange(n), n, RS * (1 + 1e-9))
    F = np.zeros_like(p)
    pot.potential_force(p, kind, ptr, idx, L0, RS, coef, np.ones(n, bool), F)
    E = np.zeros(n)
    pot.potential_energy(p, kind, ptr, idx, L0, RS, coef, np.ones(n, bool), E)
    return F, E, ptr, idx


def test_fused_force_and_energy_equal_the_separate_kernels():
    # the model's one-pass kernel (surface_tension._potential): the same bits as the two loops,
    # on a disordered drop with a wall row and a coincident pair
    rng = np.random.default_rng(7)
    g = grid(2, 12)
    p = (g[np.hypot(*g.T) < 9] + rng.uniform(-0.2, 0.2, (np.sum(np.hypot(*g.T) < 9), 2))) * L0
    p = np.vstack([p, p[:1], np.c_[np.arange(-8, 9), np.full(17, -10.0)] * L0])
    n = len(p)
    kind = np.zeros(n, np.int8)
    kind[-17:] = 1
    coef = np.array([2.0, 1.5, 0.0])
    sel = kind == 0
    ptr, idx = build_neighbour_list(p, np.arange(n), n, RS * (1 + 1e-9))
    F, E = np.full((n, 2), 9.0), np.full(n, 9.0)
    pot.potential_force(p, kind, ptr, idx, L0, RS, coef, sel, F)
    pot.potential_energy(p, kind, ptr, idx, L0, RS, coef, sel, E)
    F2, E2 = np.full((n, 2), 7.0), np.full(n, 7.0)
    pot.potential_force_energy(p, kind, ptr, idx, L0, RS, coef, sel, F2, E2)
    assert np.array_equal(F, F2) and np.array_equal(E, E2)
    assert np.abs(F[sel]).max() > 0 and np.all(F[~sel] == 0) and np.all(E2[~sel] == 0)


def test_potential_interior_and_flat_surface():
    C = ls.potential_coefficient(SIGMA, L0, RS, 2)
    coef = np.array([C, 0.0, 0.0])
    g = grid(2, 14)
    p = g[g[:, 1] <= 0] * L0
    F, E, _, _ = _forces(p, coef)
    x, y = p[:, 0] / L0, p[:, 1] / L0
    deep = (np.abs(x) < 6) & (y < -4) & (y > -9)
    assert np.abs(F[deep]).max() < 1e-12 * SIGMA
    top = (np.abs(x) < 6) & (y == 0)
    print(f"\nflat surface: force on the outermost layer {F[top, 1].mean() / SIGMA:.4f} sigma "
          f"(per unit depth), second layer {F[(np.abs(x) < 6) & (y == -1), 1].mean() / SIGMA:.4f} sigma")
    assert np.all(F[top, 1] < 0)
    assert np.abs(F[top, 0]).max() < 1e-12 * SIGMA
    assert np.abs(F.sum(axis=0)).max() < 1e-10 * SIGMA   # action = reaction


def test_potential_energy_vs_perimeter():
    C = ls.potential_coefficient(SIGMA, L0, RS, 2)
    coef = np.array([C, 0.0, 0.0])
    e_bulk = ls.potential_bulk_energy(2, 3.1, C, L0)
    # axis-aligned flat cut: exactly sigma per unit length per surface
    g = grid(2, 20)
    slab = g[(g[:, 1] <= 0) & (g[:, 1] > -12)] * L0
    # periodic in x is not available: use a wide slab and its central columns
    F, E, _, _ = _forces(slab, coef)
    x = slab[:, 0] / L0
    cols = np.abs(x) < 5
    e_col = (E[cols] - e_bulk).sum() / cols.sum() * 12      # per column (12 particles)
    print(f"\nflat slab: surface energy per column / (2 sigma l0) = {e_col / (2 * SIGMA * L0):.4f}")
    assert e_col / (2 * SIGMA * L0) == pytest.approx(1.0, rel=1e-6)
    for R in (10, 20, 40):
        p, c = disc(R)
        F, E, _, _ = _forces(p, coef)
        Reff = np.sqrt(len(p) / np.pi) * L0
        ratio = (E.sum() - len(p) * e_bulk) / (SIGMA * 2 * np.pi * Reff)
        print(f"droplet R/l0={R}: surface energy / (sigma * perimeter) = {ratio:.4f}")
        assert ratio == pytest.approx(1.0, abs=0.1)


def test_potential_mechanical_laplace():
    """Interior pressure balancing the pair forces on a static lattice droplet,
    p(0) = sum_i -F_i.r_hat/(2 pi r_i) (2D, per unit depth), vs 1/R: the
    curvature part is the Laplace jump sigma/R."""
    C = ls.potential_coefficient(SIGMA, L0, RS, 2)
    coef = np.array([C, 0.0, 0.0])
    inv_r, pres = [], []
    for R in (10, 15, 20, 30, 40):
        vals = []
        for off in [(0, 0), (0.3, 0.7), (0.5, 0.5), (0.5, 0.0)]:
            p, c = disc(R, centre=off)
            F, _, _, _ = _forces(p, coef)
            rr = np.linalg.norm(p - c, axis=1)
            m = rr > 0.5 * L0
            rad = (p[m] - c) / rr[m][:, None]
            vals.append(-((F[m] * rad).sum(axis=1) / (2 * np.pi * rr[m])).sum())
        inv_r.append(1 / (np.sqrt(len(p) / np.pi) * L0))
        pres.append(np.mean(vals))
    A = np.vstack([np.ones(len(inv_r)), inv_r]).T
    p0, a = np.linalg.lstsq(A, np.array(pres), rcond=None)[0]
    print(f"\nplain potential: p(0) = {p0:.1f} Pa + {a / SIGMA:.3f} sigma/R  "
          f"(cohesive part p0 = {p0 * L0 / SIGMA:.3f} sigma/l0)")
    assert a / SIGMA == pytest.approx(1.0, abs=0.1)


def test_potential_kind_coefficients_and_acceleration():
    C = ls.potential_coefficient(SIGMA, L0, RS, 2)
    g = grid(2, 8)
    p = g[g[:, 1] <= 0] * L0
    kind = np.where(p[:, 1] < -3.5 * L0, 1, 0).astype(np.int8)    # bottom rows are wall
    F0, _, _, _ = _forces(p, np.array([C, 0.0, 0.0]), kind)
    Fw, _, _, _ = _forces(p, np.array([C, C, 0.0]), kind)
    i = np.nonzero((np.abs(p[:, 0]) < 1e-12) & (np.abs(p[:, 1] + 2 * L0) < 1e-12))[0][0]
    assert Fw[i, 1] < F0[i, 1]          # wall attraction pulls this fluid particle down
    acc = np.zeros_like(p)
    pot.potential_acceleration(F0, 1000.0, L0, np.ones(len(p), bool), acc)
    assert np.allclose(acc, F0 / (1000.0 * L0 ** 2))


def test_ishii_sugii_force_density(c2):
    """Eq. (14) as implemented: a force density along F_i (inward on a convex
    surface with S = +1); reports its strength against sigma kappa delta."""
    C = ls.potential_coefficient(SIGMA, L0, RS, 2)
    coef = np.array([C, 0.0, 0.0])
    for R in (10, 20, 40):
        p, c = disc(R, centre=(0.3, 0.7))
        kind, ptr, idx, surf = setup(p)
        F = np.zeros_like(p)
        pot.potential_force(p, kind, ptr, idx, L0, RS, coef, np.ones(len(p), bool), F)
        out = csf.surface_curvature(p, kind, ptr, idx, surf, L0, c2, smooth_radius=3.1 * L0)
        sm = np.zeros(len(p))
        pot.mean_tangent_sine(p, kind, ptr, idx, out["normal"], RS, FLUID, surf, sm)
        S = np.zeros(len(p))
        pot.convexity_sign(out["kappa"], 0.0, surf, S)
        Fv = np.zeros_like(p)
        pot.ishii_sugii_force_density(F, sm, S, L0, 0.05, surf, Fv)
        rr = np.linalg.norm(p - c, axis=1)
        rad = (p - c) / np.maximum(rr, 1e-30)[:, None]
        fr = (Fv * rad).sum(axis=1)[surf & (S > 0)]
        target = SIGMA / (R * L0) / L0
        print(f"\nIshii-Sugii R/l0={R}: <sin phi> = {sm[surf].mean():.3f}, S=+1 on "
              f"{100 * (S[surf] > 0).mean():.0f}%, radial F_v / (sigma kappa/l0) = {fr.mean() / target:.1f}")
        assert fr.mean() < 0
        assert np.all(np.isfinite(Fv))


# ----------------------------------------------------------------------------
# wetting: the Young contact-line curvature (kernels.curvature_fit)
# ----------------------------------------------------------------------------

def _block_on_floor(tilt_deg=0.0):
    """A lattice block (unit spacing) on a floor wall whose right face
    x = 20 - y tan(tilt) leans over the liquid: contact angle 90 - tilt deg
    inside the liquid. Returns pos, kind, wall_normal."""
    from mpsmpi.kernels import DUMMY, WALL

    fl = np.array([(x + 0.5, y + 0.5) for x in range(20) for y in range(10)], float)
    fl = fl[fl[:, 0] <= 20.0 - fl[:, 1] * np.tan(np.radians(tilt_deg))]
    wl = np.array([(x + 0.5, -y - 0.5) for x in range(-10, 30) for y in range(4)], float)
    pos = np.ascontiguousarray(np.concatenate([fl, wl]))
    kind = np.concatenate([np.zeros(len(fl), np.int8), np.where(wl[:, 1] > -2, WALL, DUMMY).astype(np.int8)])
    wn = np.zeros_like(pos)
    wn[len(fl):, 1] = 1.0
    return pos, kind, wn


@pytest.mark.parametrize("tilt", [0.0, 30.0])
def test_young_contact_curvature_reads_the_wedge_angle_and_vanishes_at_theta0(tilt):
    """Per-particle theta_w scatters on a staircase face; the band's psi-weighted
    angle is within 8 deg of the wedge, and the band's net turn sum(dkappa)
    has the sign of theta0 - theta (spread or recede) and vanishes at theta0 = theta."""
    from mpsmpi.kernels.curvature_fit import (colour_normal, fitted_curvature_normal, local_contact_angle,
                                              young_contact_curvature)

    pos, kind, wn = _block_on_floor(tilt)
    n = len(pos)
    ptr, idx = build_neighbour_list(pos, np.arange(n), n, 4.3)[:2]
    pnd = np.zeros(n)
    number_density(pos, kind, ptr, idx, 2.1, np.array([True] * 3), pnd)
    surf = free_surface(pnd, lattice_constants(2, 2.1)[0], BETA) & (kind == 0)
    nrm = np.zeros((n, 2))
    colour_normal(pos, kind, ptr, idx, 3.1, np.array([True, True, False]), surf, nrm)
    k = np.zeros(n)
    nfit = np.zeros((n, 2))
    fitted_curvature_normal(pos, ptr, idx, nrm, surf, 4.0, 2.0, np.zeros((n, 0, 2)), np.zeros(n, np.int64), k, nfit)
    th_w = np.zeros(n)
    psi = np.zeros(n)
    local_contact_angle(pos, kind, wn, ptr, idx, nfit, k, surf, 3.1, 1.0, th_w, psi)
    right = (psi > 0) & (pos[:, 0] > 10)
    theta = 90.0 - tilt
    mean = np.degrees((psi[right] * th_w[right]).sum() / psi[right].sum())
    print(f"tilt {tilt}: theta_w per particle {np.round(np.degrees(th_w[right]), 1)}, psi-weighted {mean:.1f} deg "
          f"(exact {theta})")
    assert right.sum() >= 2
    assert abs(mean - theta) < 8.0
    for theta0, sign in ((theta - 30.0, -1.0), (theta + 30.0, 1.0)):
        dk = np.zeros(n)
        young_contact_curvature(th_w, psi, np.radians(theta0), dk)
        assert np.sign(dk[right].sum()) == sign      # spread (< 0) or recede (> 0)
        assert np.all(dk[~(psi > 0)] == 0.0)
    dk = np.zeros(n)
    young_contact_curvature(th_w, psi, np.radians(mean), dk)
    assert abs(dk[right].sum()) < 1e-9 * np.abs(dk[right]).sum() + 1e-12


# ---------------------------------------------------------------------------
# outer-layer fit points (kernels.curvature_fit.outermost_surface), issue 3/7


def _stretched_drop_curvature(d, R, stretch, centre, shell, outer, smoothing=4):
    """Fitted curvature of an affinely stretched lattice drop (the mode-2 strain
    x e^s, y e^-s in 2D; x e^s, (y, z) e^(-s/2) in 3D: an ellipse/spheroid)
    whose flagged surface shell is thickened to ``shell`` l0 in the polar caps
    (|cos t| > 0.8), as the stretching flow does in the moving drop (docs/journal/3d.md).
    Returns (pole-equator curvature difference / exact, pole kappa / exact)."""
    from mpsmpi.kernels.curvature_fit import (colour_normal, fitted_curvature_points, outermost_surface,
                                              spread_from_points)
    c = np.asarray(centre, float)
    p = ls.lattice_offsets(d, int(R) + 3)
    p = p[np.linalg.norm(p - c, axis=1) <= R] - c
    f = np.array([math.exp(stretch)] + [math.exp(-stretch if d == 2 else -stretch / 2)] * (d - 1))
    p = np.ascontiguousarray(p * f)
    ax = R * f
    n = len(p)
    kind = np.zeros(n, np.int8)
    ptr, idx = build_neighbour_list(p, np.arange(n), n, 4.0 * (1 + 1e-9))
    pnd = np.zeros(n)
    number_density(p, kind, ptr, idx, 2.1, np.array([True, False, False]), pnd)
    surf = free_surface(pnd, lattice_constants(d, 2.1)[0], BETA)
    # exact curvature at the ellipse/spheroid point of the same parameter angle t
    a, b = ax[0], ax[1]
    rho = np.linalg.norm(p[:, 1:], axis=1)
    t = np.arctan2(rho / b, p[:, 0] / a)
    q = np.sqrt(a ** 2 * np.sin(t) ** 2 + b ** 2 * np.cos(t) ** 2)
    k_exact = a * b / q ** 3 + (a / (b * q) if d == 3 else 0.0)
    F = ((p / ax) ** 2).sum(1)
    depth = (1 - F) / np.maximum(np.linalg.norm(2 * p / ax ** 2, axis=1), 1e-12)
    surf |= (np.abs(np.cos(t)) > 0.8) & (depth < shell)
    nrm = np.zeros((n, d))
    colour_normal(p, kind, ptr, idx, 3.1, np.array([True, False, False]), surf, nrm)
    pts = surf.copy()
    if outer:
        outermost_surface(p, kind, ptr, idx, nrm, surf, 0.5, 0.85, pts)
    k = np.zeros(n)
    fitted_curvature_points(p, ptr, idx, nrm, pts, pts, 4.0, 2.0, np.zeros((n, 0, d)), np.zeros(n, np.int64), k,
                            np.zeros((n, d)))
    for _ in range(smoothing):          # the effect's pipeline: smooth over the points, hand down to the rest
        ks = np.zeros(n)
        csf.smooth_on_surface(p, ptr, idx, k, pts, 3.1, ks)
        k = np.where(pts, ks, 0.0)
    ks = np.zeros(n)
    spread_from_points(p, ptr, idx, k, surf, pts, 3.1, ks)
    k = np.where(pts, k, ks)
    cs = np.abs(np.cos(t[surf]))
    pole, eq = cs > 0.9, cs < 0.3
    kk, ke = k[surf], k_exact[surf]
    return ((kk[pole].mean() - kk[eq].mean()) / (ke[pole].mean() - ke[eq].mean()),
            kk[pole].mean() / ke[pole].mean())


@pytest.mark.parametrize("angle", [0.0, 18.0, 30.0, 45.0, 63.0])
def test_outermost_surface_is_one_lattice_layer_on_2d_planes(angle):
    from mpsmpi.kernels.curvature_fit import colour_normal, outermost_surface
    p, nv, tv = half_plane(angle, offset=0.0)
    p = np.ascontiguousarray(p / L0)
    n = len(p)
    kind = np.zeros(n, np.int8)
    ptr, idx = build_neighbour_list(p, np.arange(n), n, 4.0)
    pnd = np.zeros(n)
    number_density(p, kind, ptr, idx, 2.1, np.array([True, False, False]), pnd)
    h = p @ nv
    lat = p @ tv
    surf = free_surface(pnd, lattice_constants(2, 2.1)[0], BETA) & (h > h.max() - 3)
    nrm = np.zeros((n, 2))
    colour_normal(p, kind, ptr, idx, 3.1, np.array([True, False, False]), surf, nrm)
    pts = np.zeros(n, np.bool_)
    outermost_surface(p, kind, ptr, idx, nrm, surf, 0.5, 0.85, pts)
    win = np.abs(lat) < 8
    # the outermost layer: the top of each lattice column along the dominant normal axis, so within
    # max|n_a| l0 (the column step) below the highest particle
    print(f"\nangle {angle}: {surf[win].sum()} flagged, {pts[win].sum()} outer, depth range "
          f"{h.max() - h[pts & win].min():.3f} l0")
    assert pts[win].sum() > 0
    assert h.max() - h[pts & win].min() < np.abs(nv).max() + 1e-9
    assert (h[win & surf & ~pts] < h.max() - 0.49).all()


@pytest.mark.parametrize("centre", [(0.0, 0.0), (0.3, 0.1)])
def test_outer_fit_follows_a_stretched_ellipse_with_a_thickened_polar_shell(centre):
    """R/l0 = 20, a/b = e^0.34 = 1.40; exact pole-equator curvature difference known.
    Measured: the all-point fit reads 0.43-0.59 of it with a 2-2.5 l0 polar shell
    (0.88-1.11 with one layer); the outer-point fit 0.99-1.12 with or without."""
    for shell in (0.0, 2.0, 2.5):
        r_all, _ = _stretched_drop_curvature(2, 20, 0.17, centre, shell, outer=False)
        r_out, pole_out = _stretched_drop_curvature(2, 20, 0.17, centre, shell, outer=True)
        print(f"\ncentre {centre} shell {shell} l0: pole-equator difference / exact: all points {r_all:.3f}, "
              f"outer points {r_out:.3f} (pole kappa / exact {pole_out:.3f})")
        assert abs(r_out - 1.0) < 0.15
        assert abs(pole_out - 1.0) < 0.06
        if shell > 0:
            assert r_all < 0.65          # the bias the outer points remove (the test sees it)
