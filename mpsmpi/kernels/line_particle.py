"""The contact line's particles found by their place, not by their number density.

A contact-line particle is a fluid particle of a wall's first fluid layer
(height above the first layer's centre below l0/2, the wall's own normal)
with no fluid beyond it along the wall: the outermost particle of the
wetted patch. The free-surface test n_i < beta n0 misses it when it sinks
into the wall lattice's pocket (n*/n0 0.6 -> 0.95-1.01 before every slip of
the 2D sessile drop, docs/journal/contact_line.md 8.3): wall particles
below it make up for the gas beside it. Its place along the wall does not
depend on n: the fluid around it lies on one side, inwards.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .curvature_fit import column_top, nearest_wall


@nb.njit(cache=True)
def line_particles(pos, kind, wall_normal, ptr, idx, reach, l0, depth, width, out):
    """out_i = True for the owned fluid particles that are a contact line's outermost first-layer particle.

    For fluid i with a wall j within ``reach`` + l0 (``nearest_wall``) and
    height h_i = (x_i - x_j).n_j - l0 below l0/2 above the first layer:

        m_i = sum_k [(x_k - x_i) - ((x_k - x_i).n_j) n_j]   (m)

    over the fluid neighbours k within ``reach`` (m) is the wall-plane first
    moment of the fluid around i; it points inwards at the edge of the wetted
    patch, so t_i = -m_i/|m_i| is the outward direction along the wall. i is
    on the line when no fluid lies beyond it along t_i: ``column_top`` (the
    fluid within ``width`` of the axis t_i) <= ``depth`` (m). Inside the
    patch the first layer has fluid on every side along the wall, so any t_i
    finds fluid one spacing beyond i. Halo particles count as neighbours k
    only (``pos``, ``kind`` cover the halo, ``out`` the owned rows).
    """
    n = len(ptr) - 1
    d = pos.shape[1]
    r2max = reach * reach
    axis = np.zeros((n, d))
    for i in range(n):
        out[i] = False
        if kind[i] != 0:
            continue
        bj, h = nearest_wall(pos, kind, wall_normal, ptr, idx, i, reach + l0, l0)
        if bj < 0 or h - 0.5 * l0 >= 0.5 * l0:
            continue
        m = np.zeros(d)
        for q in range(ptr[i], ptr[i + 1]):
            k = idx[q]
            if kind[k] != 0:
                continue
            dn = 0.0
            r2 = 0.0
            for a in range(d):
                dx = pos[k, a] - pos[i, a]
                dn += dx * wall_normal[bj, a]
                r2 += dx * dx
            if r2 >= r2max:
                continue
            for a in range(d):
                m[a] += pos[k, a] - pos[i, a] - dn * wall_normal[bj, a]
        mm = 0.0
        for a in range(d):
            mm += m[a] * m[a]
        if mm < (1e-6 * l0) ** 2:
            continue        # fluid on every side (or none): no outward direction
        mm = np.sqrt(mm)
        for a in range(d):
            axis[i, a] = -m[a] / mm
        out[i] = column_top(pos, kind, ptr, idx, axis, i, width) <= depth
