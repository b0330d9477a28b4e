"""Equilibrium contact angle of a sessile-drop run, compared with theta0.

The angle is measured on the run's last frame: its free-surface particles
(a fluid particle with ``n_i < beta n0``, PND over fluid, wall and dummy
particles within ``re_pnd l0``; :func:`surface_flags`) are fitted by the 2D
Young-Laplace drop of the same area (N l0^2) and axis (the particles' mean x)
whose wall angle is the fit parameter, with the particle centres l0/2 inside
its surface (rows within 1.5 l0 of the wall left out;
:func:`analysis.contact_angle.young_laplace_angle`). Only the drop's connected
set is fitted (:func:`analysis.contact_angle.drop_body`): particles left stuck
on the wall by a receding line are not the drop. The angle is inside the
liquid; the reference is the scene's static angle ``wetting.contact_angle``
(degrees). The circle fits of earlier versions are kept as
``angle_circle_lower`` (lower half of the drop) and ``angle_all_points``.
Beside the last frame's angle, ``angle_late_mean`` / ``_min`` / ``_max`` give
the same fit over the frames of the run's last fifth (``LATE_FRACTION``): a
drop whose line still sloshes swings by a few degrees between frames, and the
mean is the angle it swings about. ``centroid_height_late_range`` is how far
the drop's body still moves up and down over those frames: a 150 deg drop
that bounces on its foot reads 19-21 deg per l0 of centroid height
(docs/journal/surface_tension.md), so a range of a few tenths of l0 says that its
last frame is not an equilibrium.

Why the Young-Laplace fit (measured on lattice particles filling exact
Bond-0.13 drops, three lattice offsets): it reads 30.3-30.6 / 60.1-60.8 /
88.2-89.8 / 119.3-119.9 / 150.0-151.4 deg for 30 / 60 / 90 / 120 / 150 at
R/l0 = 20, where the lower-half circle read 27.4 deg at 30 and 157.6 at 150
on exact circular caps (the flagged particles sit 0.6 l0 under the surface,
and the short arc amplifies it) (``tests/test_surface_tension.py``).

:func:`contact_angles` does this for every run of a study::

    from analysis.contact_angles import contact_angles
    ds = contact_angles("wetting_angles")
    ds.angle_error.to_series()
"""
from __future__ import annotations

import numpy as np

from mpsmpi.harness.campaign import RESULTS_DIR

from .load import measure_runs

__all__ = ["surface_flags", "measure_contact_angle", "contact_angles", "VARIABLES"]

VARIABLES = {
    "angle": {"units": "degree", "long_name": "equilibrium contact angle (Young-Laplace fit of the surface particles)"},
    "angle_circle_lower": {"units": "degree", "long_name": "contact angle of a circle fitted to the lower half of the drop"},
    "angle_all_points": {"units": "degree", "long_name": "contact angle of a circle fitted to every surface point"},
    "theta0": {"units": "degree", "long_name": "static contact angle of the scene"},
    "angle_error": {"units": "degree", "long_name": "angle - theta0"},
    "radius": {"units": "m", "long_name": "radius of the circle fitted to the lower half"},
    "base_half_width": {"units": "m", "long_name": "half the wetted length"},
    "rms_residual": {"units": "m", "long_name": "rms distance of the surface particles from the Young-Laplace drop, minus l0/2"},
    "n_surface": {"units": "1", "long_name": "surface particles fitted"},
    "t_frame": {"units": "s", "long_name": "time of the measured frame"},
    "n_left_out": {"units": "1", "long_name": "fluid particles off the drop's connected set, not fitted"},
    "angle_late_mean": {"units": "degree", "long_name": "mean of the Young-Laplace fit over the last fifth of the run"},
    "angle_late_min": {"units": "degree", "long_name": "smallest Young-Laplace fit over the last fifth of the run"},
    "angle_late_max": {"units": "degree", "long_name": "largest Young-Laplace fit over the last fifth of the run"},
    "angle_apex": {"units": "degree",
                   "long_name": "angle of the Young-Laplace drop of the body's area through its apex (top + l0/2)"},
    "centroid_height_late_range": {"units": "m",
                                   "long_name": "range of the drop body's centroid height over the last fifth of the run"},
    "wetted_length": {"units": "m", "long_name": "the drop body's first layer on the wall (centres within 1.5 l0 of "
                                                 "it), end to end, plus l0 (each particle an l0 cell)"},
    "wetted_length_cap": {"units": "m", "long_name": "width of the equilibrium 2D Young-Laplace drop of the body's "
                                                     "area at theta0 and the scene's Bond number, at the height of "
                                                     "the first layer's centres"},
}
LATE_FRACTION = 0.2   # the frames with t >= (1 - LATE_FRACTION) t_last give the angle_late_* values


def surface_flags(fluid_pos, other_pos, l0, re_over_l0=2.1, beta=0.97, other_kind=None, count_ratio=0.0):
    """Free-surface flags of fluid particles: ``n_i < beta n0`` (or, with
    ``count_ratio`` > 0, ``N_i < count_ratio N0``: mpsmpi.free_surface).

    ``n_i = sum_j w(r_ij)``, ``w = re/r - 1`` (Koshizuka & Oka 1996) over fluid
    and ``other_pos`` (wall, dummy) particles within ``re = re_over_l0 l0``;
    ``n0`` and ``N0`` are the interior values on the square/cubic lattice. Positions in m.
    """
    from mpsmpi.free_surface import free_surface
    from mpsmpi.kernels.neighbours import build_neighbour_list
    from mpsmpi.kernels.operators import lattice_constants, number_density

    fluid_pos = np.asarray(fluid_pos, dtype=float)
    other_pos = np.asarray(other_pos, dtype=float).reshape(-1, fluid_pos.shape[1])
    nf, d = fluid_pos.shape
    pos = np.ascontiguousarray(np.concatenate([fluid_pos, other_pos]))
    kind = np.concatenate([np.zeros(nf, np.int8), np.ones(len(other_pos), np.int8) if other_kind is None
                           else np.asarray(other_kind, np.int8)])
    gid = np.arange(len(pos), dtype=np.int64)
    re = re_over_l0 * l0
    ptr, idx = build_neighbour_list(pos, gid, nf, re)
    n = np.zeros(nf)
    number_density(pos, kind, ptr, idx, re, np.array([True, True, True]), n)
    n0, _, count0 = lattice_constants(d, re_over_l0)
    return free_surface(n, n0, beta, count_ratio, count0, (pos, kind, ptr, idx, re))


def _young_laplace_fit(scene, pos_all, wall):
    """(Young-Laplace fit dict, drop-body positions, surface flags) of one frame's fluid positions."""
    from .contact_angle import drop_body, young_laplace_angle

    pos = pos_all[drop_body(pos_all, scene.l0)]   # particles left on the wall are not the drop
    surf = surface_flags(pos, wall.position.values, scene.l0, scene.kernel.re_pnd, scene.surface.beta,
                         wall.kind.values)
    wall_y = scene.walls[0].lo[-1]   # floor and tank: the fluid side is at lo[-1]
    g = -scene.gravity.g[-1] if scene.gravity is not None else 0.0
    yl = young_laplace_angle(pos[surf], wall_y, len(pos) * scene.l0 ** scene.dim, float(pos[:, 0].mean()),
                             scene.surface_tension.sigma, scene.material.density, g, offset=0.5 * scene.l0,
                             exclude_below=1.5 * scene.l0)
    return yl, pos, surf


def measure_contact_angle(scene, path) -> dict:
    """Angle, theta0 and fit details of one 2D sessile-drop run (keys of VARIABLES)."""
    from mpsmpi.output import frame_times, open_frames

    from .contact_angle import contact_angle, young_laplace_apex_angle_2d, young_laplace_profile_2d

    if scene.dim != 2 or scene.wetting is None or not scene.walls:
        raise ValueError("needs a 2D scene with the wetting effect and a wall")
    times = frame_times(path)
    # only the late frames are read (the last frame is the last of them)
    first = int(np.searchsorted(times, (1 - LATE_FRACTION) * times[-1], side="left"))
    frames = open_frames(path, frames=slice(first, None))
    wall = open_frames(path, "wall", frames=slice(-1, None))
    times = frames.time.values
    late_angles, late_heights = [], []
    for f in range(len(times)):
        pos_all = frames.position.values[f]
        pos_all = pos_all[np.isfinite(pos_all[:, 0])]
        yl, pos, surf = _young_laplace_fit(scene, pos_all, wall)
        late_angles.append(yl["angle_deg"])
        late_heights.append(float(pos[:, -1].mean()))
    wall_y = scene.walls[0].lo[-1]
    l0 = scene.l0
    g = -scene.gravity.g[-1] if scene.gravity is not None else 0.0
    res = contact_angle(pos[surf], wall_y, exclude_below=1.5 * l0, lower_fraction=0.5)
    full = contact_angle(pos[surf], wall_y, exclude_below=1.5 * l0)
    theta0 = scene.wetting.contact_angle
    apex = young_laplace_apex_angle_2d(len(pos) * l0 ** 2, float(pos[:, 1].max()) - wall_y + 0.5 * l0,
                                       scene.surface_tension.sigma, scene.material.density, g)
    # the foot is read on the first layer, whose centres stand about l0/2 above the wall: the cap is read at
    # that height too (at 150 deg the cap is 1.7 l0 wider there than on the wall, at 30 deg 1.7 l0 narrower)
    first = pos[:, 1] < wall_y + 1.5 * l0
    foot = pos[first, 0]
    cap_x, cap_y = young_laplace_profile_2d(theta0, len(pos) * l0 ** 2, scene.surface_tension.sigma,
                                            scene.material.density, g)
    cap_width = _width_at(cap_x, cap_y, float(pos[first, 1].mean()) - wall_y if first.any() else 0.0)
    return {"angle": yl["angle_deg"], "theta0": theta0, "angle_error": yl["angle_deg"] - theta0, "angle_apex": apex,
            "angle_late_mean": float(np.mean(late_angles)), "angle_late_min": float(np.min(late_angles)),
            "angle_late_max": float(np.max(late_angles)),
            "centroid_height_late_range": float(np.ptp(late_heights)),
            "angle_circle_lower": res["angle_deg"], "angle_all_points": full["angle_deg"],
            "radius": res["radius"], "base_half_width": res["base_half_width"],
            "rms_residual": yl["rms_residual"], "n_surface": int(surf.sum()), "n_left_out": len(pos_all) - len(pos),
            "t_frame": float(times[-1]),
            "wetted_length": float(np.ptp(foot)) + l0 if len(foot) else 0.0,
            "wetted_length_cap": cap_width}


def _width_at(x, y, h):
    """Width of a symmetric drop profile (x, y from one contact point over the apex to the other, y = 0 on the
    wall) at the height ``h``: twice |x| where the profile, followed from its contact point, first reaches h
    (the outermost crossing: an obtuse drop overhangs its foot)."""
    half = len(x) // 2
    xs, ys = x[:half], y[:half]
    k = int(np.argmax(ys >= h)) if (ys >= h).any() else len(ys) - 1
    if k == 0:
        return float(2.0 * abs(xs[0]))
    f = (h - ys[k - 1]) / (ys[k] - ys[k - 1])
    return float(2.0 * abs(xs[k - 1] + f * (xs[k] - xs[k - 1])))


def contact_angles(study, quick: bool = False, results=RESULTS_DIR):
    """Equilibrium angle of every run of a study against theta0, as an xarray Dataset over its axes."""
    return measure_runs(study, measure_contact_angle, VARIABLES, quick, results)
