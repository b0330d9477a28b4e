"""Open all runs of a study as one xarray Dataset.

A study's output folder (``results/studies/<name>[/quick]``, written by
``mpsmpi campaign``) holds ``status.json`` (the study's axes, every point's
parameters and state) and one ``<point-id>.h5`` per complete point.

:func:`load_study` stacks the runs' per-step diagnostics:

* **product studies** (``[axes]``): dimensions are the axes — named by their
  short key (``l0``, ``model``, ``rtol``, ``np``), the dotted scene key in the
  coordinate's ``scene_key`` attribute — plus ``time``. Points that are not
  complete (failed, pending) are NaN.
* **explicit studies** (``[[points]]``): dimension ``point`` (the point ids)
  plus ``time``, the parameters as coordinates along ``point``.

Runs have different time steps, so every observable is **linearly
interpolated onto one common uniform time grid** from the earliest first
sample to the latest last sample, with the largest median time step of the
runs as spacing (at most ``max_samples`` samples); outside a run's own time
span its values are NaN. The grid is for plotting and comparing; measurements
(periods, angles, fronts) read each run's own samples (:func:`runs`).

Per run (over the axes, not time): ``run_wall_s`` (s, the solver's step-loop
wall time), ``run_job_wall_s`` (s, the whole ``mpirun`` job as timed by the
campaign, including start-up and JIT loading; for a point of a ``--batch``
job its own run inside the job, without the shared imports: a job's first
point also loads the numba kernels, ~0.5 s), ``run_steps``,
``run_n_particles`` (fluid + wall + dummy), ``run_particle_steps``
(``n_particles * steps``), ``run_ranks``, ``point_id`` and ``state``
(done / failed / pending). Fixed ``[set]`` overrides are scalar coordinates
named by their dotted key. Every variable and coordinate carries CF ``units``
where it has a dimension.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import xarray as xr

from mpsmpi.harness.campaign import (DONE, RESULTS_DIR, file_status, find_campaign, load_campaign, read_status,
                             short_names)
from mpsmpi.output import open_diagnostics

__all__ = ["study_dir", "runs", "load_study", "measure_runs", "param_units"]

# CF units of scene parameters, by the last component of their dotted key
PARAM_UNITS = {
    "l0": "m", "t_end": "s", "dt_max": "s", "dt_min": "s", "every": "s", "density": "kg m-3",
    "nu": "m2 s-1", "sigma": "N m-1", "contact_angle": "degree", "radius": "m", "amplitude": "m s-1",
    "compressibility": "Pa-1", "rtol": "1", "max_it": "1", "courant": "1", "viscous_number": "1",
    "capillary_number": "1", "relaxation": "1", "beta": "1", "count_ratio": "1", "re_pnd": "1",
    "re_lap": "1", "re_st": "1", "rs": "1", "skin": "1", "smoothing": "1", "np": "1",
    "distance": "1", "restitution": "1", "mode": "1",
}


def param_units(key: str) -> str | None:
    """CF units of a (dotted) scene key, or None for text values and unknown keys."""
    return PARAM_UNITS.get(key.split(".")[-1])


def study_dir(study, quick: bool = False, results=RESULTS_DIR) -> Path:
    """A study's output folder from a folder, a campaign file or a study name."""
    p = Path(study)
    if p.is_dir():
        return p
    camp = find_campaign(study)
    if camp.is_file():
        return load_campaign(camp, quick=quick, validate=False).out_dir(results)
    return Path(results) / str(study) / ("quick" if quick else "")


def runs(study, quick: bool = False, results=RESULTS_DIR) -> tuple[dict, list[dict]]:
    """(status.json of the study, one record per point).

    A record: ``id``, ``params``, ``overrides``, ``np``, ``state`` (done only if
    ``<id>.h5`` is complete, else the campaign's failed/pending), ``reason``,
    ``job_wall_s``, ``path``, ``base`` (the point's scene file: its own where the
    study sweeps ``base``, else the study's); for done points also ``wall_s`` (s), ``steps``,
    ``n_particles``, ``ranks``, ``l0`` (m) from the run file's attributes.
    """
    out = study_dir(study, quick, results)
    status = read_status(out)
    if not status:
        raise FileNotFoundError(f"{out}: no status.json (run `mpsmpi campaign` first)")
    import h5py

    recs = []
    for p in status["points"]:
        path = out / f"{p['id']}.h5"
        st = file_status(path) if path.exists() else None
        done = st is not None and st[0] == "complete"
        rec = {"id": p["id"], "params": p["params"], "overrides": p["overrides"], "np": p.get("np"),
               "state": DONE if done else (p["state"] if p["state"] != DONE else "pending"),
               "reason": p.get("reason", ""), "job_wall_s": p.get("wall_s"), "path": path,
               "base": p.get("base") or status["base"]}
        if done:
            with h5py.File(path, "r", locking=False) as f:
                a = f.attrs
                rec.update(wall_s=float(a["wall_s"]), steps=int(a["steps"]), n_particles=int(a["n_particles"]),
                           ranks=int(a["ranks"]), l0=float(a["l0"]))
        recs.append(rec)
    return status, recs


def _grid(diags, max_samples):
    times = [d.time.values for d in diags if d.sizes["time"]]
    if not times:
        return np.zeros(0)
    t0, t1 = min(t[0] for t in times), max(t[-1] for t in times)
    steps = [np.median(np.diff(t)) for t in times if t.size > 1]
    dt = max(steps) if steps else 0.0
    n = int(round((t1 - t0) / dt)) + 1 if dt > 0 else 1
    return np.linspace(t0, t1, max(1, min(n, max_samples)))


def _on_grid(t, v, grid):
    out = np.full(grid.shape, np.nan)
    if t.size == 0:
        return out
    tol = 1e-9 * max(abs(grid[-1]), 1e-300)
    inside = (grid >= t[0] - tol) & (grid <= t[-1] + tol)
    out[inside] = np.interp(grid[inside], t, v)
    return out


def _dim_names(keys, reserved):
    """Short names of the swept keys; the dotted key where a short one would clash."""
    short = short_names(keys)
    return {k: (k if short[k] in reserved else short[k]) for k in keys}


RESERVED = {"time", "point", "point_id", "state"} | {f"run_{n}" for n in ("wall_s", "job_wall_s", "steps",
                                                                          "n_particles", "particle_steps", "ranks")}


def _layout(status, recs, reserved):
    """(dims, shape, where, coords) of a study's per-run arrays.

    Product studies: one dimension per axis (short key names), ``where[id]``
    the index tuple of each point; explicit studies: dimension ``point`` with
    the parameters as coordinates along it.
    """
    axes = status.get("axes")
    keys = [k for k, _ in axes] if axes else list(dict.fromkeys(k for r in recs for k in r["params"]))
    dim_of = _dim_names(keys, reserved)
    if axes:
        dims = [dim_of[k] for k, _ in axes]
        shape = tuple(len(v) for _, v in axes)
        where = {r["id"]: tuple(list(vals).index(r["params"][k]) for k, vals in axes) for r in recs}
        coords = {dim_of[k]: (dim_of[k], list(vals), _coord_attrs(k)) for k, vals in axes}
        return dims, shape, where, coords
    dims, shape = ["point"], (len(recs),)
    where = {r["id"]: (i,) for i, r in enumerate(recs)}
    coords = {"point": ("point", [r["id"] for r in recs])}
    for k in keys:
        vals = [r["params"].get(k) for r in recs]
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals if v is not None)
        vals = [np.nan if v is None else v for v in vals] if numeric else ["" if v is None else str(v)
                                                                          for v in vals]
        coords[dim_of[k]] = ("point", vals, _coord_attrs(k))
    return dims, shape, where, coords


def measure_runs(study, measure, variables, quick: bool = False, results=RESULTS_DIR) -> xr.Dataset:
    """One measurement per done run of a study, as a Dataset over the study's axes.

    ``measure(scene, path) -> dict`` is called for every complete run with its
    scene (the point's base scene with its overrides); ``variables`` maps each
    key of that dict to be kept onto its CF attributes (``units``,
    ``long_name``). A run that cannot be measured (``measure`` raises
    ValueError, KeyError or IndexError) is NaN, with the reason in the
    ``reason`` variable; failed and pending points are NaN with their state.
    """
    from mpsmpi.scene import load_scene

    status, recs = runs(study, quick, results)
    dims, shape, where, coords = _layout(status, recs, set(variables) | RESERVED | {"reason"})
    arrays = {k: np.full(shape, np.nan) for k in variables}
    reason = np.full(shape, "", dtype=object)
    state = np.full(shape, "", dtype=object)
    for r in recs:
        at = where[r["id"]]
        state[at] = r["state"]
        if r["state"] != DONE:
            reason[at] = r["reason"] or r["state"]
            continue
        try:
            values = measure(load_scene(r["base"], r["overrides"]), r["path"])
        except (ValueError, KeyError, IndexError) as e:
            reason[at] = f"not measurable: {e}"
            continue
        for k in variables:
            arrays[k][at] = values.get(k, np.nan)
    data = {k: (dims, arrays[k], dict(a)) for k, a in variables.items()}
    data["state"] = (dims, state, {"long_name": "done, failed or pending"})
    data["reason"] = (dims, reason, {"long_name": "why a point has no measurement"})
    return xr.Dataset(data, coords=coords, attrs={"study": status["study"], "analysis": status["analysis"],
                                                  "base": status["base"]})


def load_study(study, quick: bool = False, results=RESULTS_DIR, max_samples: int = 2000) -> xr.Dataset:
    """All runs of a study in one Dataset (layout in the module docstring)."""
    status, recs = runs(study, quick, results)
    done = [r for r in recs if r["state"] == DONE]
    if not done:
        raise ValueError(f"{study_dir(study, quick, results)}: no complete run yet")
    diags = {r["id"]: open_diagnostics(r["path"]) for r in done}
    grid = _grid(list(diags.values()), max_samples)
    names, units, long_names = [], {}, {}
    for d in diags.values():
        for v in d.data_vars:
            if v != "step" and v not in units:
                names.append(v)
                units[v] = d[v].attrs.get("units", "1")
                long_names[v] = d[v].attrs.get("long_name", v)

    reserved = set(names) | RESERVED
    dims, shape, where, coords = _layout(status, recs, reserved)
    data = {}
    for v in names:
        arr = np.full(shape + grid.shape, np.nan)
        for r in done:
            d = diags[r["id"]]
            if v in d:
                arr[where[r["id"]]] = _on_grid(d.time.values, d[v].values.astype(float), grid)
        data[v] = (dims + ["time"], arr, {"units": units[v], "long_name": long_names[v]})

    def per_run(fn, attrs, dtype=float, fill=np.nan):
        arr = np.full(shape, fill, dtype=dtype)
        for r in recs:
            val = fn(r)
            if val is not None:
                arr[where[r["id"]]] = val
        return (dims, arr, attrs)

    data["run_wall_s"] = per_run(lambda r: r.get("wall_s"), {"units": "s", "long_name": "solver step-loop wall time"})
    data["run_job_wall_s"] = per_run(lambda r: r.get("job_wall_s"),
                                     {"units": "s", "long_name": "mpirun job wall time (with start-up)"})
    data["run_steps"] = per_run(lambda r: r.get("steps"), {"units": "1", "long_name": "time steps"})
    data["run_n_particles"] = per_run(lambda r: r.get("n_particles"),
                                      {"units": "1", "long_name": "particles (fluid, wall and dummy)"})
    data["run_particle_steps"] = per_run(
        lambda r: r["n_particles"] * r["steps"] if "steps" in r else None,
        {"units": "1", "long_name": "particles x time steps"})
    data["run_ranks"] = per_run(lambda r: r.get("ranks"), {"units": "1", "long_name": "MPI ranks"})
    data["point_id"] = per_run(lambda r: r["id"], {"long_name": "point id (run file name)"}, object, "")
    data["state"] = per_run(lambda r: r["state"], {"long_name": "done, failed or pending"}, object, "")

    for k, v in (status.get("set") or {}).items():
        coords[k] = ((), v if not isinstance(v, list) else json.dumps(v), _coord_attrs(k))
    coords["time"] = ("time", grid, {"units": "s", "standard_name": "time",
                                     "long_name": "simulated time (common grid, linear interpolation)"})
    attrs = {"study": status["study"], "analysis": status["analysis"], "base": status["base"],
             "campaign": status["campaign"], "quick": int(bool(status.get("quick"))),
             "description": status.get("description", ""), "axes": json.dumps(status.get("axes")),
             "set": json.dumps(status.get("set") or {})}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _coord_attrs(key):
    a = {"scene_key": key, "long_name": key}
    u = param_units(key)
    if u is not None:
        a["units"] = u
    return a
