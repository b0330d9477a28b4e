"""Split the water drop's energy rule into its parts, frame by frame.

    python tools/water_energy.py RUN.h5|PROBE.npz [--period T] [--scene jobs/water_drop.toml]

The record (mpsmpi.harness.drops.water_drop_records) reads E = KE + sigma P,
P the perimeter of the colour field's 0.5 level line, and asks the growth of
its one-period running mean after period 1 to stay <= 1e-3. P of a drop
grows either because its area A grows (P ~ 2 sqrt(pi A) for a fixed shape)
or because its outline gets longer at fixed area (roughness, or a shape
change). So per frame: KE, P, the area A_c enclosed by the same level line
(cells with c > 0.5), the second-moment area A_2 = 4 pi sqrt(det I) (I the
particles' mean central second-moment tensor, m^2: for particles filling an
ellipse of semi-axes a, b uniformly I = diag(a^2, b^2) / 4, so A_2 = pi a b)
and the shape factor P / (2 sqrt(pi A_c)) (1 for a circle); and the
outline's radius r(theta) along 256 rays from the centroid, whose Fourier
modes above 6 are the roughness (their amplitude, rms, in l0) and whose
mode-2 amplitude over the mean radius is the deformation.
Printed: each quantity's one-period mean at the record's first window, its
largest relative growth from there (the record's own measure) and the last
window's mean against the first (relative).
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np


def load(path):
    """(t, pos, vel) of the frames of a run file or of a water_probe.py npz."""
    if str(path).endswith(".npz"):
        d = np.load(path)
        return d["f_t"], d["f_pos"].astype(np.float64), d["f_vel"].astype(np.float64)
    from mpsmpi.output import open_frames

    fr = open_frames(path)
    return fr.time.values, fr.position.values, fr.velocity.values


def outline_radius(c, h, lo, centre, n_rays=256, level=0.5):
    """r(theta) of the level line along rays from ``centre`` (m), bilinear c, first crossing outward."""
    th = 2 * np.pi * np.arange(n_rays) / n_rays
    rmax = 0.5 * h * min(c.shape)
    rs = np.arange(0.0, rmax, 0.05 * h)
    x = centre[0] + rs[None, :] * np.cos(th)[:, None]
    y = centre[1] + rs[None, :] * np.sin(th)[:, None]
    gx = (x - lo[0]) / h
    gy = (y - lo[1]) / h
    i = np.clip(np.floor(gx).astype(int), 0, c.shape[0] - 2)
    j = np.clip(np.floor(gy).astype(int), 0, c.shape[1] - 2)
    fx, fy = gx - i, gy - j
    v = (c[i, j] * (1 - fx) * (1 - fy) + c[i + 1, j] * fx * (1 - fy) + c[i, j + 1] * (1 - fx) * fy
         + c[i + 1, j + 1] * fx * fy) - level
    r = np.empty(n_rays)
    for k in range(n_rays):
        out = np.nonzero(v[k] < 0)[0]
        out = out[out > 0]
        m = out[0] if len(out) else len(rs) - 1
        r[k] = rs[m - 1] + (rs[m] - rs[m - 1]) * v[k, m - 1] / (v[k, m - 1] - v[k, m])
    return r


def frame_parts(pos, vel, l0, rho, sigma):
    """The parts of one 2D frame's energy (module docstring): KE and SE = sigma P (J/m), P (m), A_c and
    A_2 (m^2), the shape factor, the roughness (l0), the mode-2 amplitude (relative) and the outline's
    mean radius r_mean (m). ``pos``, ``vel`` (m, m/s) of every particle; rows with a non-finite
    position (lost particles) are left out of the outline and the areas."""
    from mpsmpi.harness.stress import COLOUR_SPACING, COLOUR_WIDTH, colour_field, contour_length

    pos = pos[np.isfinite(pos).all(axis=1)]
    c, h = colour_field(pos, l0)
    s = COLOUR_WIDTH * l0
    # colour_field does not return its grid's origin: this is its own pad, 4 s + h, below the particles
    lo = pos.min(axis=0) - (4.0 * s + COLOUR_SPACING * l0)
    P = contour_length(c, 0.5, h)
    A_c = float((c > 0.5).sum()) * h * h
    cen = pos.mean(axis=0)
    dx = pos - cen
    I = dx.T @ dx / len(pos)
    A_2 = 4 * math.pi * math.sqrt(max(np.linalg.det(I), 0.0))
    r = outline_radius(c, h, lo, cen)
    spec = np.fft.rfft(r) / len(r)
    rough = math.sqrt(2 * float((np.abs(spec[7:]) ** 2).sum())) / l0
    mode2 = 2 * abs(spec[2]) / float(spec[0].real)
    ke = 0.5 * rho * l0 ** 2 * float(np.nansum(vel ** 2))
    return dict(KE=ke, SE=sigma * P, P=P, A_c=A_c, A_2=A_2, shape=P / (2 * math.sqrt(math.pi * A_c)),
                rough_l0=rough, mode2=mode2, r_mean=float(spec[0].real))


def period_growth(t, v, t_ref, period):
    """(first one-period mean after t_ref + T/2, max growth of the running mean from it, last minus
    first; both relative). The growth is the record's :func:`mpsmpi.harness.stress.energy_growth`
    (tests/test_water_tools.py compares them); this one also returns the first and last means."""
    from mpsmpi.harness.stress import period_means

    means = period_means(t, v, t_ref, period)
    if not len(means):
        return math.nan, math.nan, math.nan
    return means[0], (means.max() - means[0]) / abs(means[0]), (means[-1] - means[0]) / abs(means[0])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--scene", default="jobs/water_drop.toml")
    ap.add_argument("--period", type=float, default=None, help="s (default: the record's reference at R_A)")
    ap.add_argument("--table", default=None, help="write the per-frame parts here (npz)")
    a = ap.parse_args(argv)
    from mpsmpi.scene import load_scene

    sc = load_scene(a.scene)
    t, pos, vel = load(a.run)
    T = a.period
    if T is None:
        from analysis.viscous_cylinder import viscous_cylinder_mode

        n = int(np.isfinite(pos[0]).all(axis=1).sum())
        R_A = sc.l0 * math.sqrt(n / math.pi)      # harness.drops.area_radius, from the frames (an npz too)
        T = viscous_cylinder_mode(sc.surface_tension.sigma, sc.material.density, R_A, sc.viscosity.nu, 2)[1]
    rows = [frame_parts(pos[k], vel[k], sc.l0, sc.material.density, sc.surface_tension.sigma)
            for k in range(len(t))]
    cols = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    cols["E"] = cols["KE"] + cols["SE"]
    print(f"{a.run}: {len(t)} frames to t = {t[-1] * 1e3:.2f} ms, T = {T * 1e3:.4f} ms")
    print(f"{'quantity':10s} {'first mean':>12s} {'max growth':>11s} {'last-first':>11s}")
    for k in ("E", "KE", "SE", "P", "A_c", "A_2", "shape", "rough_l0", "mode2", "r_mean"):
        m0, g, last = period_growth(t, cols[k], T, T)
        print(f"{k:10s} {m0:12.6g} {g:11.3e} {last:11.3e}")
    if a.table:
        np.savez(a.table, t=t, **cols)
    return 0


if __name__ == "__main__":
    sys.exit(main())
