"""Per-step sums and extrema over a rank's owned particles, in one pass each
(the step's diagnostics and its Courant limit; numpy took a pass, and a
temporary, per quantity: 12 ms of a 1e5-particle step on 1 rank, now ~1 ms).

The sums are plain sequential sums in particle order (numpy's are pairwise),
so the diagnostics differ from the numpy ones in the last bits only.
"""
import numba as nb
import numpy as np

from . import FLUID


@nb.njit(cache=True)
def max_displacement2(pos, pos0):
    """max |r_i - r0_i|^2 over every row (m^2; 0 if there are none): how far any particle
    moved since ``pos0`` (the kept neighbour list's build, ``[kernel] keep_skin``)."""
    best = 0.0
    for i in range(pos.shape[0]):
        s = 0.0
        for a in range(pos.shape[1]):
            s += (pos[i, a] - pos0[i, a]) ** 2
        if s > best:
            best = s
    return best


@nb.njit(cache=True)
def max_fluid_speed2(vel, kind):
    """max |u_i|^2 over the fluid particles (m^2/s^2; 0 if there are none)."""
    d = vel.shape[1]
    best = 0.0
    for i in range(len(kind)):
        if kind[i] != FLUID:
            continue
        v2 = vel[i, 0] * vel[i, 0]
        for a in range(1, d):
            v2 += vel[i, a] * vel[i, a]
        if v2 > best:
            best = v2
    return best


@nb.njit(cache=True)
def step_statistics(pos, vel, kind, surface, pnd, lo, hi, sums, big):
    """Diagnostics of the owned particles (``pos``, ``vel``: the first n rows are used).

    ``sums`` (7 + 2d): sum |u|^2 over fluid (m^2/s^2), fluid count, fluid
    surface count, sum of the PND over interior fluid, interior fluid count,
    count of particles with a non-finite position or velocity, count outside
    [lo, hi], then sum x_a and sum x_a^2 over fluid (m, m^2).
    ``big`` (2d + 1): max x_a, -min x_a over fluid (m; -inf without fluid),
    max |u|^2 over fluid (m^2/s^2; -inf without fluid).
    """
    n = len(kind)
    d = pos.shape[1]
    for k in range(len(sums)):
        sums[k] = 0.0
    for k in range(len(big)):
        big[k] = -np.inf
    for i in range(n):
        finite = True
        out = False
        for a in range(d):
            if not (np.isfinite(pos[i, a]) and np.isfinite(vel[i, a])):
                finite = False
            if pos[i, a] < lo[a] or pos[i, a] > hi[a]:
                out = True
        if not finite:
            sums[5] += 1.0
        if out:
            sums[6] += 1.0
        if kind[i] != FLUID:
            continue
        v2 = vel[i, 0] * vel[i, 0]
        for a in range(1, d):
            v2 += vel[i, a] * vel[i, a]
        sums[0] += v2
        sums[1] += 1.0
        if surface[i]:
            sums[2] += 1.0
        else:
            sums[3] += pnd[i]
            sums[4] += 1.0
        for a in range(d):
            x = pos[i, a]
            sums[7 + a] += x
            sums[7 + d + a] += x * x
            if x > big[a]:
                big[a] = x
            if -x > big[d + a]:
                big[d + a] = -x
        if v2 > big[2 * d]:
            big[2 * d] = v2
