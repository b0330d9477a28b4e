"""Why a resting MPS tank does not stay at rest: the min-shift pressure gradient
gives a square lattice a negative stiffness against rows sliding over each other.

The MPS pressure gradient with the minimum shift (Koshizuka & Oka 1996),

    <grad P>_i = d/n0 sum_j (P_j - P^_i) r_ij/|r_ij|^2 w(|r_ij|),   P^_i = min_j P_j,

is a sum of central, repulsive pair forces f(r) = (P_j - P^_i) w(r)/r. Moving
one whole lattice row by delta along itself changes the force on its
particles by -k delta, with (per particle, bonds to the other rows only)

    k = d/(n0 rho l0^2) sum_{j not in the row} (P_j - P^_i) [cos^2(t) (-f'(r)) - sin^2(t) f(r)/r] l0^2

(t the bond's angle to the row). The sin^2 term, from bonds across the row,
is destabilising; on the square lattice it wins for every weight function,
so under any positive shift the lattice buckles by rows sliding: in a tank at
rest, where P_i - P^_i ~ rho g (2 l0), the slide grows at sqrt(-k). A
triangular lattice has k > 0.

    python tools/shear_stiffness.py            # lattice sums (dimensionless)
    python tools/shear_stiffness.py --tank     # k measured in jobs/hydrostatic.toml, per row

Numbers are quoted in docs/validation.md ("Resting tank, long runs").
"""
from __future__ import annotations

import argparse
import math

import numpy as np

WEIGHTS = {
    "MPS re/r - 1": lambda r, re: re / r - 1.0,
    "(1 - r/re)^2": lambda r, re: (1.0 - r / re) ** 2,
    "Wendland C2": lambda r, re: (1.0 - r / re) ** 4 * (1.0 + 4.0 * r / re),
}


def lattice_points(kind, reach=8):
    """Offsets (x, y) of a 2D lattice of unit area per site; rows are along x at height y."""
    if kind == "square":
        return [(float(i), float(j)) for i in range(-reach, reach + 1) for j in range(-reach, reach + 1)]
    a = math.sqrt(2.0 / math.sqrt(3.0))       # triangular lattice of the same density
    return [((i + 0.5 * (j % 2)) * a, j * math.sqrt(3.0) / 2.0 * a)
            for i in range(-reach, reach + 1) for j in range(-reach, reach + 1)]


def row_slide_stiffness(weight, re, kind="square"):
    """(k, n0): k in units of shift/(rho l0^2) for a uniform shift P_j - P^_i = 1; n0 = sum w."""
    n0 = k = 0.0
    h = 1e-6
    for x, y in lattice_points(kind):
        r = math.hypot(x, y)
        if r == 0.0 or r >= re:
            continue
        n0 += weight(r, re)
        if abs(y) < 1e-12:
            continue                                 # the row's own bonds move with it
        f = lambda s: weight(s, re) / s              # noqa: E731
        dfdr = (f(r + h) - f(r - h)) / (2 * h)
        k += (x / r) ** 2 * (-dfdr) - (y / r) ** 2 * f(r)
    return 2.0 / n0 * k, n0


def tank_stiffness(steps=300):
    """k of each fluid row in the hydrostatic tank (units g/l0), from the solver's own kernels."""
    from mpsmpi.kernels import FLUID
    from mpsmpi.kernels.neighbours import build_neighbour_list
    from mpsmpi.kernels.operators import gradient_scalar
    from mpsmpi.scene import load_scene
    from mpsmpi.stepper import Simulation

    sc = load_scene("jobs/hydrostatic.toml", {"time.dt_max": 1e-4})
    sim = Simulation(sc)
    for _ in range(steps):          # the pressure field forms; the slide is still ~1e-3 l0
        sim.step()
    p, l0, rho = sim.parts, sc.l0, sc.material.density
    mask = np.array([True, True, False])

    def accel(pos):
        ptr, idx = build_neighbour_list(pos, p.gid, p.n, 1.01 * sim.ctx.re_pnd)
        g = np.zeros_like(pos)
        gradient_scalar(pos, p.kind, ptr, idx, p.pressure, sim.ctx.re_pnd, p.dim / sim.ctx.n0, mask, True, g)
        return -g / rho

    fluid = p.kind == FLUID
    x0 = p.pos[fluid, 0].min()
    rows = np.round((p.pos[:, 1] - p.pos[fluid, 1].min()) / l0).astype(int)
    cols = np.round((p.pos[:, 0] - x0) / l0).astype(int)
    a0, delta = accel(p.pos), 1e-3 * l0
    out = []
    for r in range(rows[fluid].max() + 1):
        sel = fluid & (rows == r)
        moved = p.pos.copy()
        moved[sel, 0] += delta
        inner = sel & (cols >= 4) & (cols <= cols[fluid].max() - 4)
        k = -(accel(moved)[inner, 0] - a0[inner, 0]).mean() / delta
        out.append((r, k / (abs(sc.gravity.g[-1]) / l0)))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tank", action="store_true", help="measure k per row in jobs/hydrostatic.toml")
    args = ap.parse_args(argv)
    if args.tank:
        rows = tank_stiffness()
        print("row (bottom = 0)   k / (g/l0)")
        for r, k in rows:
            print(f"{r:3d}   {k:+.3f}")
        ks = [k for _, k in rows]
        print(f"mean k = {np.mean(ks):+.3f} g/l0 -> slide grows at sqrt(-k g/l0) = {math.sqrt(max(-np.mean(ks), 0)):.2f}"
              " sqrt(g/l0) (kinetic energy at twice that)")
        return 0
    print("row-slide stiffness per unit shift, d/n0 sum(...), in shift/(rho l0^2); negative = rows slide")
    for kind in ("square", "triangular"):
        for name, w in WEIGHTS.items():
            cells = " ".join(f"re={re}: {row_slide_stiffness(w, re, kind)[0]:+.3f}" for re in (2.1, 3.1, 4.0))
            print(f"{kind:10s} {name:14s} {cells}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
