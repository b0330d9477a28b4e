"""The contact line's particles found by their place, not by their number density.

A contact-line particle is a fluid particle of a wall's first fluid layer
(height above the first layer's centre below l0/2, the wall's own normal)
with no fluid of that layer beyond it along the wall: the outermost particle of the
wetted patch. The free-surface test n_i < beta n0 misses it when it sinks
into the wall lattice's pocket (n*/n0 0.6 -> 0.95-1.01 before every slip of
the 2D sessile drop, docs/journal/contact_line.md 8.3): wall particles
below it make up for the gas beside it. Its place along the wall does not
depend on n: the fluid around it lies on one side, inwards. Above an
upper density (``pnd_max``) it is left to the PND test: a particle held at
its Laplace pressure does not resist compression, and a kept one squeezed
to 0.2 l0 by its neighbour was shot out of the 60 deg drop at 6 ms.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .curvature_fit import nearest_wall
from .operators import distance2


@nb.njit(cache=True)
def line_particles(pos, kind, wall_normal, ptr, idx, pnd, pnd_max, reach, l0, depth, width, out):
    """out_i = True for the owned fluid particles that are a contact line's outermost first-layer particle.

    For fluid i with a wall j within ``reach`` + l0 (``nearest_wall``), height
    above the wall's surface h_i = (x_i - x_j).n_j - l0/2 below l0 (the first
    layer, whose centres sit at l0/2) and number
    density ``pnd``_i < ``pnd_max``:

        m_i = sum_k [(x_k - x_i) - ((x_k - x_i).n_j) n_j]   (m)

    over the fluid neighbours k within ``reach`` (m) is the wall-plane first
    moment of the fluid around i; it points inwards at the edge of the wetted
    patch, so t_i = -m_i/|m_i| is the outward direction along the wall. i is
    on the line when no fluid k of its layer lies beyond it along t_i:
    none with (x_k - x_i).t_i > ``depth``, k's height above the wall's surface
    h_i + (x_k - x_i).n_j below l0 (the first layer, as i) and the rest of
    x_k - x_i shorter than ``width`` (m). Inside the patch the first
    layer has fluid on every side along the wall, so any t_i finds fluid one
    spacing beyond i; a particle lifted onto the next row over the line (the
    overhang of a receding 120 deg line) does not hide the one below it.
    Halo particles count as neighbours k only (``pos``, ``kind`` cover the
    halo; ``pnd``, ``out`` the owned rows).
    """
    n = len(ptr) - 1
    d = pos.shape[1]
    r2max = reach * reach
    for i in range(n):
        out[i] = False
        if kind[i] != 0 or pnd[i] >= pnd_max:
            continue
        bj, h = nearest_wall(pos, kind, wall_normal, ptr, idx, i, reach + l0, l0)
        if bj < 0 or h >= l0:
            continue
        nw = wall_normal[bj]
        m = np.zeros(d)
        for q in range(ptr[i], ptr[i + 1]):
            k = idx[q]
            if kind[k] != 0:
                continue
            dn = 0.0
            r2 = 0.0
            for a in range(d):
                dx = pos[k, a] - pos[i, a]
                dn += dx * nw[a]
                r2 += dx * dx
            if r2 < r2max:
                for a in range(d):
                    m[a] += pos[k, a] - pos[i, a] - dn * nw[a]
        mm = np.sqrt(np.sum(m * m))
        if mm < 1e-6 * l0:
            continue        # fluid on every side (or none): no outward direction
        t = -m / mm
        beyond = False
        for q in range(ptr[i], ptr[i + 1]):
            k = idx[q]
            if kind[k] != 0:
                continue
            along = 0.0
            dn = 0.0
            r2 = 0.0
            for a in range(d):
                dx = pos[k, a] - pos[i, a]
                along += dx * t[a]
                dn += dx * nw[a]
                r2 += dx * dx
            if along > depth and h + dn < l0 and r2 - along * along - dn * dn < width * width:
                beyond = True
                break
        out[i] = not beyond


@nb.njit(cache=True)
def line_distance_weight(pos, ptr, idx, line, sel, band, psi):
    """The Young term's band weight by the distance from the contact line (1/m), in place:

        psi_i = 2 (1 - s_i/band) / band  for s_i < band,  0 otherwise,

    for the owned ``sel`` particles, s_i = |x_i - x_L| the distance to the nearest
    contact-line particle L (``line``, over the local particles, halo included; i
    itself when it is one). int psi ds = 1 along an interface that starts at the
    line. Why: the uncompensated Young force acts at the line; spread by the height
    above the wall (``curvature_fit.local_contact_angle``) it is uniform along a
    receding foot that lies flat on the wall, so the line particle has the same
    Laplace pressure as its inner neighbours and nothing pushes it inwards: the
    receding drops left their outermost particles on the wall
    (docs/journal/contact_line.md section 11). Measured from the line, the
    pressure is highest at the line particle and falls inwards, so it pushes the
    line particle in first. A band particle with no line particle within
    ``band`` has no line to carry and gets psi = 0."""
    for i in range(len(ptr) - 1):
        if not sel[i]:
            continue
        best = 0.0 if line[i] else np.inf     # no line particle in the row: s = inf, psi = 0
        for q in range(ptr[i], ptr[i + 1]):
            j = idx[q]
            if line[j]:
                best = min(best, distance2(pos, i, j))
        s = np.sqrt(best)
        psi[i] = 2.0 * (1.0 - s / band) / band if s < band else 0.0
