"""Mirror symmetry of a particle set (the study's first open problem), 2D and 3D.

The mirror error at time t is max_i |x_i(t) - M x_twin(i)(t)| / R, where M
mirrors about the plane (2D: line) ``x_axis = c`` through the initial
centroid, normal to coordinate ``axis`` (default 0: the left-right mirror of
the study), and twin(i) is the particle whose initial position is the mirror
image of i's. Exact symmetry gives 0 (up to round-off). In 3D a drop filled
symmetrically about its centre (mpsmpi.geometry) has a twin for every axis.
"""
from __future__ import annotations

import numpy as np


def mirror_twins(pos0, x_c, tol, axis=0):
    """Index of each particle's mirror twin in the initial frame (-1 if none)."""
    mirrored = pos0.copy()
    mirrored[:, axis] = 2 * x_c - mirrored[:, axis]
    key = np.round(pos0 / tol).astype(np.int64)
    lookup = {tuple(k): i for i, k in enumerate(key)}
    mk = np.round(mirrored / tol).astype(np.int64)
    return np.array([lookup.get(tuple(k), -1) for k in mk])


def mirror_error(pos0, pos_t, radius, tol=None, axis=0):
    """Max mirror distance / radius between every particle and its twin's image
    (mirror normal to coordinate ``axis``; positions (n, d), d = 2 or 3)."""
    pos0 = np.asarray(pos0, float)
    pos_t = np.asarray(pos_t, float)
    x_c = float(pos0[:, axis].mean())
    tol = tol or 1e-6 * radius
    twin = mirror_twins(pos0, x_c, tol, axis)
    if np.any(twin < 0):
        raise ValueError(f"{int((twin < 0).sum())} particles have no mirror twin: the initial set is not symmetric")
    image = pos_t[twin].copy()
    image[:, axis] = 2 * x_c - image[:, axis]
    return float(np.sqrt(((pos_t - image) ** 2).sum(axis=1)).max() / radius)
