"""Scene files (TOML) parsed into frozen, validated dataclasses.

A scene says what to simulate: geometry, material, which physical effects are
on (a top-level table per effect: its presence turns it on), numerics and
output. Every error names the file, the dotted key and the reason, so a
researcher can fix a scene from the one-line message alone.

The keys are declared (``mpsmpi.params``): the tables of the effects in their
own modules (``mpsmpi.effects.REGISTRY`` names them; a module is imported
only when its table is in the scene), the other tables here. This module
reads the declarations and adds the checks that tie tables to the geometry.

Lengths are in metres, times in seconds, densities in kg/m^3, kinematic
viscosity in m^2/s, surface tension in N/m, angles in degrees.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .effects import REGISTRY, declaration
from .params import (Computed, ReadContext, SceneError, Table, TableReader, choice, custom, flag, integer, number,
                     read_table, read_values, run_scene_checks, text, vector)
from .moving_wall import GATE
from .ppe_source import RATE_SOURCES, SOURCES

# ----------------------------------------------------------------------------
# the tables that are not effects


def _file_name_reason(name):
    if name in ("", ".", "..") or any(c in name for c in "/\\\0"):
        return f"must be usable as a file name (no '/', '\\' or NUL), got {name!r}"
    return None


ROOT = Table("", "the top level of a scene", (
    text("name", Computed(lambda c: Path(c.path).stem if c.path != "<memory>" else "scene",
                          "the file's name without `.toml`"),
         "the run's name: the result is `<output.dir>/<name>.h5`", valid=_file_name_reason),
    integer("dim", 2, "number of space dimensions, 2 or 3",
            valid=lambda d: None if d in (2, 3) else f"must be 2 or 3, got {d}"),
    number("l0", doc="initial particle spacing", unit="m", gt=0),
), presence="required")


def _increasing(values, given):
    lo, hi = values["lo"], values["hi"]
    if any(b <= a for a, b in zip(lo, hi)):
        return "hi", f"must exceed lo in every component, got lo={list(lo)} hi={list(hi)}"
    return None


DOMAIN = Table("domain", "the box that holds every particle", (
    vector("lo", doc="lower corner of the domain", unit="m"),
    vector("hi", doc="upper corner of the domain", unit="m"),
), checks=(_increasing,), presence="required")


def _dt_max_within_t_end(v, given):
    if v["dt_max"] > v["t_end"]:
        return "dt_max", f"must not exceed time.t_end ({v['t_end']}), got {v['dt_max']}"
    return None


def _dt_min_below_dt_max(v, given):
    if v["dt_min"] >= v["dt_max"]:
        return "dt_min", f"must be below time.dt_max ({v['dt_max']}), got {v['dt_min']}"
    return None


TIME = Table("time", "time stepping: dt = min(dt_max, courant l0 / max |u|, the effects' limits)", (
    number("t_end", doc="end time", unit="s", gt=0),
    number("dt_max", doc="largest time step", unit="s", gt=0),
    number("courant", 0.2, "Courant number C: dt <= C l0 / max |u|", gt=0, le=1.0),
    number("viscous_number", 0.2, "dt <= viscous_number l0^2 / nu (with `[viscosity]`)", gt=0, le=1.0),
    number("capillary_number", 0.5, "dt <= capillary_number sqrt(rho l0^3 / (2 pi sigma)) "
                                     "(with `[surface_tension]`)", gt=0, le=2.0),
    number("dt_min", 0.0, "a step below this is a divergence: the run stops (0: off)", unit="s", ge=0),
    number("max_speed", None, "a fluid particle faster than this is a divergence: the run stops", unit="m/s",
           gt=0),
), checks=(_dt_max_within_t_end, _dt_min_below_dt_max), presence="required", class_name="TimeControl")


def _petsc_options(t, key, ctx):
    """[pressure.petsc_options] as ((key, value), ...) strings, checked by PETSc's own names."""
    t = t.sub(key)
    if t is None:
        return ()
    from .pressure_poisson import check_petsc_options

    out = []
    for k, v in t.data.items():
        t.used.add(k)
        if isinstance(v, bool):
            v = "true" if v else "false"
        if not isinstance(v, (str, int, float)):
            raise t.err(k, f"PETSc option values must be strings or numbers, got {v!r}")
        out.append((k.lstrip("-"), str(v)))
    try:
        check_petsc_options(out)
    except ValueError as e:
        key, reason = e.args
        raise t.err(key, reason) from None
    return tuple(out)


def _relaxation_time_with_its_source(values, given):
    if values["source"] in RATE_SOURCES and values["relaxation_time"] <= 0:
        return "relaxation_time", f"a time > 0 (s) is required by source = {values['source']!r}"
    if values["source"] not in RATE_SOURCES and "relaxation_time" in given:
        return "relaxation_time", f"applies to source = {', '.join(map(repr, RATE_SOURCES))} only"
    return None


def _mph_keys_with_their_model(values, given):
    if values["model"] != "mph" and "wall" in given:
        return "wall", "applies to model = 'mph' only"
    for key in ("bulk_modulus", "bulk_viscosity"):
        if values["model"] == "mph" and values[key] <= 0:
            return key, "a value > 0 is required by model = 'mph'"
        if values["model"] != "mph" and key in given:
            return key, "applies to model = 'mph' only"
    return None


PRESSURE = Table("pressure", "the pressure Poisson equation and its solver", (
    choice("model", ("mps", "mph"), "mps",
           "`\"mps\"`: the PPE with P = 0 on free-surface particles (Koshizuka & Oka 1996); `\"mph\"`: Kondo's "
           "compression-only pressure with an implicit bulk viscosity on every particle, no free-surface condition "
           "(an SPD system solved by the same CG + AMG; for `surface_tension.model = \"attraction\"`; "
           "mpsmpi/pressure_mph.py, docs/journal/attraction.md)"),
    number("bulk_modulus", 0.0, "kappa of model = \"mph\": P = kappa max(0, psi) + lambda dpsi/dt (required by it, "
                                "refused by \"mps\")", unit="Pa", ge=0, default_doc="0 (none)"),
    number("bulk_viscosity", 0.0, "lambda of model = \"mph\" (required by it, refused by \"mps\")", unit="Pa s",
           ge=0, default_doc="0 (none)"),
    choice("wall", ("particles", "smooth"), "particles",
           "the wall of model = \"mph\": `\"particles\"` its particles in the pressure number density, each "
           "with a pressure of its own; `\"smooth\"` a rigid wall of mean density: each wall particle's share "
           "averaged along its face (flat lattice-axis faces), no wall pressure, so a fluid layer sliding along "
           "the wall meets no lattice corrugation (mpsmpi/kernels/mph_wall.py, docs/journal/attraction.md "
           "section 13; refused by \"mps\")"),
    choice("source", tuple(SOURCES), "pnd",
           "source of the PPE: the PND deviation (Koshizuka & Oka 1996) or the velocity divergence mixed with "
           "it (Tanaka & Masunaga 2010), relaxed per step (`relaxation`), or with `relaxation_time`: "
           "`\"pnd_rate\"` gamma = dt/tau, `\"pnd_eos\"` gamma = (dt/tau)^2 (a fixed stiffness: the drop's "
           "period does not move with dt), `\"mixed_rate\"` (mpsmpi/ppe_source.py, docs/journal/convergence.md)"),
    number("relaxation", 1.0, "gamma, the weight of the PND deviation term (the share of a density error "
                              "removed per step)", gt=0, le=1.0),
    number("relaxation_time", 0.0, "tau of the `*_rate` and `pnd_eos` sources (required by them, refused by "
                                   "the others)", unit="s", ge=0, default_doc="0 (none)"),
    number("compressibility", 0.0, "Ikeda et al. 2001's artificial compressibility alpha", unit="1/Pa", ge=0),
    flag("clip_negative", True, "set negative pressures to 0 (P >= 0)"),
    number("rtol", 1e-8, "relative tolerance of the CG solve", gt=0, le=0.1),
    integer("max_it", 1000, "most CG iterations of one solve", ge=1),
    custom("petsc_options", _petsc_options, (), table=True,
           doc="any KSP/PC option of PETSc's options database (`--petsc` on the command line adds more)",
           default_doc="below 5500 fluid + wall particles in 2D (1e5 in 3D) CG + Jacobi, above CG + hypre "
                       "BoomerAMG with l1-Gauss-Seidel down/up sweeps, in 2D strong threshold 0.5, in 3D HMIS "
                       "coarsening, one aggressive level, ext+i interpolation with P_max 4; naming ksp_type or a pc_ "
                       "option keeps BoomerAMG's defaults under it (docs/performance.md)"),
    integer("preconditioner_reuse_steps", 0,
            "keep the AMG set-up for up to this many further steps (set up again when the CG iterations rise, "
            "when more than 0.1 % of the rows entered or left the free surface, or when the row partition "
            "changes); 10 takes 25-50 % off a dam-break step (docs/journal/performance.md, \"Preconditioner "
            "reuse repaired\"); the step after each checkpoint sets up afresh, so a resumed run stays "
            "bit-identical", ge=0, default_doc="0 (set up every step)"),
    choice("surface_gradient", ("standard", "corrected"), "standard",
           "pressure gradient of free-surface particles that carry a surface pressure: the standard MPS form, "
           "or the corrective matrix, exact for linear P on their one-sided neighbourhood (with "
           "`[velocity_filter]` the water drop oscillates cleanly, docs/journal/stability.md section 10.4)"),
), checks=(_relaxation_time_with_its_source, _mph_keys_with_their_model), presence="optional")

def _beta_leave_above_beta(values, given):
    if 0 < values["beta_leave"] <= values["beta"]:
        return "beta_leave", (f"must exceed beta = {values['beta']} (a surface particle leaves the surface "
                              f"above beta_leave n0; 0 turns the hysteresis off), got {values['beta_leave']}")
    return None


SURFACE = Table("surface", "the free-surface test", (
    number("beta", 0.97, "a particle is on the free surface if n < beta n0", gt=0, le=1.0),
    number("count_ratio", 0.0, "> 0: also on the surface if N < count_ratio N0 (Lee et al. 2011); 0: off",
           ge=0, le=1.0),
    number("beta_leave", 0.0, "> 0: a hysteresis of the flag: a particle on the free surface in the last step "
           "stays there until n > beta_leave n0 (beta < beta_leave <= 1), so a particle whose n sits at beta n0 "
           "does not flicker between the surface and the PPE every step; 0: off", ge=0, le=1.0),
), checks=(_beta_leave_above_beta,), presence="optional")

KERNEL = Table("kernel", "radii of the MPS weight, over l0", (
    number("re_pnd", 2.1, "radius of the PND and the gradient", unit="l0", ge=1.2, le=6.0),
    number("re_lap", 3.1, "radius of the Laplacian", unit="l0", ge=1.2, le=6.0),
    number("skin", 0.6, "extra neighbour-list radius, so that one list serves a whole step", unit="l0", ge=0.2,
           le=2.0),
    number("keep_skin", 0.0, "> 0: a neighbour list longer by this (and the particles' order and the halo) is "
           "kept over steps, each step taking its lists from it (the same entries, in the kept order); rebuilt "
           "when a particle has moved more than half of it since the build (a Verlet list); 0: a list every step",
           unit="l0", ge=0.0, le=2.0),
), presence="optional")

OUTPUT = Table("output", "what a run writes", (
    number("every", 0.0, "simulated time between particle frames (0: the first and the last only)", unit="s",
           ge=0),
    text("dir", "results", "folder of the result file (no NUL)"),
    number("progress_every", 10.0, "wall time between progress lines", unit="s", gt=0),
    integer("checkpoint_every", 500, "steps between checkpoints (`<result>.ckpt.h5`; 0: off)", ge=0),
), presence="optional")

PARALLEL = Table("parallel", "the domain decomposition", (
    choice("decomposition", ("slabs", "bisection"), "slabs",
           "how the ranks share the domain: slabs along x, or bisection (a box per rank, from recursive "
           "coordinate bisection by cost)"),
    integer("rebalance_every", 50, "steps between rebalancing the slabs or boxes (0: off)", ge=0),
), presence="optional")

MATERIAL = Table("material", "the fluid", (
    number("density", 1000.0, "density rho", unit="kg/m^3", gt=0),
), presence="optional")


def _damping_within_duration(values, given):
    if values["damping_time"] > values["duration"]:
        return "damping_time", (f"must not exceed duration ({values['duration']:g} s): the drag would not act "
                                f"for one damping time, got {values['damping_time']:g}")
    return None


RELAXED_START = Table("relaxed_start", "before the clock starts, the particles settle at rest under the scene's own "
                                       "model with a velocity drag, then the initial velocities are applied on the "
                                       "relaxed positions (mpsmpi/relaxed_start.py)", (
    number("duration", doc="time the particles relax from rest (the clock runs from -duration to 0)", unit="s",
           gt=0),
    number("damping_time", doc="tau of the drag u <- u exp(-dt/tau) applied to the fluid after every relaxation "
                               "step (at most duration)", unit="s", gt=0),
), checks=(_damping_within_duration,), presence="switch")

# read in this order (an error in an earlier table is the one reported)
SETTINGS = (TIME, PRESSURE, SURFACE, KERNEL, OUTPUT, PARALLEL, MATERIAL, RELAXED_START)

Material, TimeControl, Pressure, Surface = MATERIAL.cls, TIME.cls, PRESSURE.cls, SURFACE.cls
Kernel, Output, Parallel = KERNEL.cls, OUTPUT.cls, PARALLEL.cls


# ----------------------------------------------------------------------------
# geometry: [[fluid]] and [[wall]]


VELOCITY_FIELD = Table("velocity_field", "an initial potential-flow velocity field about the shape's centre", (
    choice("kind", ("mode",), "mode", "a surface mode of a circle or ellipse"),
    integer("mode", 2, "the mode number n", ge=2),
    number("amplitude", doc="the mode's velocity at radius R", unit="m/s"),
    number("angle", 0.0, "2D: the direction of the mode's first antinode from the x axis (turns the mode "
           "off the lattice's axes)", unit="deg"),
), presence="switch")
VelocityField = VELOCITY_FIELD.cls


@dataclass(frozen=True)
class Fluid:
    shape: str                    # "rectangle" | "ellipse" | "circle"
    lo: tuple | None = None
    hi: tuple | None = None
    center: tuple | None = None
    semi_axes: tuple | None = None
    velocity: tuple | None = None
    velocity_field: Any = None    # VelocityField | None
    clip_lo: tuple | None = None   # keep only particles inside [clip_lo, clip_hi] (e.g. a cap on a floor)
    clip_hi: tuple | None = None


def _positive_axes(ax):
    return f"must be > 0, got {list(ax)}" if min(ax) <= 0 else None


def _read_velocity_field(t, key, ctx):
    return read_table(VELOCITY_FIELD, t.sub(key), ctx)


# the keys of a [[fluid]]; which of them a fluid takes depends on its shape (_fluid)
FLUID = Table("fluid", "a block of fluid particles on the initial lattice (any number of [[fluid]])", (
    choice("shape", ("rectangle", "ellipse", "circle", "box", "ellipsoid", "sphere"),
           doc="`box`, `ellipsoid`, `sphere`: the 3D names of `rectangle`, `ellipse`, `circle`"),
    vector("lo", doc="rectangle: lower corner", unit="m"),
    vector("hi", doc="rectangle: upper corner", unit="m"),
    vector("center", doc="circle, ellipse: centre", unit="m"),
    number("radius", doc="circle: radius", unit="m", gt=0),
    vector("semi_axes", doc="ellipse: semi-axes, each > 0", unit="m", valid=_positive_axes),
    vector("velocity", None, "initial uniform velocity", unit="m/s", default_doc="at rest"),
    vector("clip_lo", None, "keep only the particles above this corner, e.g. a cap on a floor", unit="m"),
    vector("clip_hi", None, "keep only the particles below this corner", unit="m"),
    custom("velocity_field", _read_velocity_field, table=True, default_doc="none",
           doc="circle, ellipse: an initial velocity field, with the keys below"),
), presence="required")

# 3D names of the same shapes (docs/journal/3d.md)
_SHAPE_ALIAS = {"box": "rectangle", "ellipsoid": "ellipse", "sphere": "circle"}


def _fluid(t, ctx):
    key = FLUID.param
    shape = key("shape").value(t, ctx)
    shape = _SHAPE_ALIAS.get(shape, shape)
    kw: dict[str, Any] = {"shape": shape}
    if shape == "rectangle":
        kw["lo"] = key("lo").value(t, ctx)
        kw["hi"] = key("hi").value(t, ctx)
        bad = _increasing(kw, set(t.data))
        if bad:
            raise t.err(*bad)
    else:
        kw["center"] = key("center").value(t, ctx)
        if shape == "circle":
            kw["semi_axes"] = (key("radius").value(t, ctx),) * ctx.dim
        else:
            kw["semi_axes"] = key("semi_axes").value(t, ctx)
    for k in ("velocity", "clip_lo", "clip_hi"):
        kw[k] = key(k).value(t, ctx)
    if shape == "rectangle" and t.sub("velocity_field") is not None:
        raise t.err("velocity_field", "needs a circle or ellipse (it is a mode about the centre)")
    kw["velocity_field"] = key("velocity_field").value(t, ctx)
    t.done()
    return Fluid(**kw)


WALL = Table("wall", "a wall of fixed particles: wall layers plus dummy layers behind them (any number of [[wall]])", (
    choice("shape", ("tank", "box", "floor"), doc="`tank` (open top), `box` (closed) or `floor`"),
    vector("lo", doc="lower corner of the inner (wetted) face", unit="m"),
    vector("hi", doc="upper corner of the inner face", unit="m"),
    integer("layers", 2, "wall particle layers, which enter the PPE", ge=1, le=6),
    integer("dummy_layers", 2, "dummy layers behind them, which only complete the PND", ge=0, le=6),
), checks=(_increasing,), presence="required")
Wall = WALL.cls


def _array_of_tables(root, name, reader, ctx, required):
    root.used.add(name)
    items = root.data.get(name, [])
    if isinstance(items, dict):
        items = [items]
    if not isinstance(items, list):
        raise root.err(name, "must be an array of tables ([[%s]])" % name)
    if required and not items:
        raise root.err(name, "at least one is required")
    return tuple(reader(TableReader(it, f"{name}[{k}]", root.path), ctx) for k, it in enumerate(items))


def declared_tables() -> list[tuple[str, Table]]:
    """Every declared table as (label, Table), in the order of the option
    table; the label is how a scene writes the table ("" the top level).
    Imports every effect module."""
    out = [("", ROOT), ("domain", DOMAIN), ("[fluid]", FLUID), ("fluid.velocity_field", VELOCITY_FIELD),
           ("[wall]", WALL), ("[gate]", GATE), ("material", MATERIAL), ("time", TIME)]
    out += [(name, declaration(name)) for name in REGISTRY]
    out += [(t.name, t) for t in SETTINGS if t not in (MATERIAL, TIME)]
    return out


def declared_table(name) -> Table:
    """The declared table ``name`` (an effect's imports its module)."""
    if name in REGISTRY:
        return declaration(name)
    return {t.name: t for t in (ROOT, DOMAIN, FLUID, VELOCITY_FIELD, WALL, GATE, *SETTINGS)}[name]


# ----------------------------------------------------------------------------
# the scene


def _scene_class():
    """The Scene dataclass: the fixed fields plus one per effect table of the
    registry (None when the scene does not turn that effect on)."""
    fields = [("name", str), ("dim", int), ("l0", float), ("domain_lo", tuple), ("domain_hi", tuple),
              ("material", Any), ("time", Any), ("fluids", tuple), ("walls", tuple, field(default=())),
              ("gates", tuple, field(default=()))]
    fields += [(name, Any, field(default=None)) for name in REGISTRY]
    fields += [(t.name, Any, field(default_factory=t.cls)) for t in (PRESSURE, SURFACE, KERNEL, OUTPUT, PARALLEL)]
    fields += [(RELAXED_START.name, Any, field(default=None))]     # a switch: None unless the scene asks
    fields += [("path", str, field(default="<memory>")), ("text", str, field(default=""))]

    def effects(self) -> tuple:
        """Names of the physical effects this scene turns on, in step order."""
        return tuple(n for n in REGISTRY if getattr(self, n) is not None)

    def replace(self, **kw):
        return dataclasses.replace(self, **kw)

    cls = dataclasses.make_dataclass("Scene", fields, frozen=True,
                                     namespace={"effects": property(effects), "replace": replace})
    cls.__module__ = __name__
    cls.__doc__ = "A validated scene: geometry, material, numerics, output, and the effects it turns on."
    return cls


Scene = _scene_class()


def _read_effects(root, ctx):
    """The effect tables, in registry order; a table whose computed defaults
    read another (``Table.reads``) is read after it. A module is imported only
    when its table is in the scene."""
    parsed = ctx.tables

    def read(name):
        if name in parsed:
            return
        if not root.has(name):
            parsed[name] = None
            return
        table = declaration(name)
        for dep in table.reads:
            read(dep)
        parsed[name] = read_table(table, root.sub(name), ctx)

    for name in REGISTRY:
        read(name)
    return {name: parsed[name] for name in REGISTRY}


def parse_scene(data: dict, path: str = "<memory>", text: str = "") -> Scene:
    """Validate a scene given as a TOML-like dict."""
    root = TableReader(data, "", path)
    ctx = ReadContext(path=path)
    top = read_values(ROOT, root, ctx)
    ctx.dim = dim = top["dim"]
    dom = read_table(DOMAIN, root.sub("domain", required=True), ctx)
    lo, hi = dom.lo, dom.hi
    for table in SETTINGS:
        sub = root.sub(table.name, required=table.presence == "required")
        ctx.tables[table.name] = read_table(table, sub, ctx)
    effects = _read_effects(root, ctx)
    fluids = _array_of_tables(root, "fluid", _fluid, ctx, required=True)
    walls = _array_of_tables(root, "wall", lambda t, c: read_table(WALL, t, c), ctx, required=False)
    gates = _array_of_tables(root, "gate", lambda t, c: read_table(GATE, t, c), ctx, required=False)
    root.done()

    settings = {t.name: ctx.tables[t.name] for t in SETTINGS}
    scene = Scene(name=top["name"], dim=dim, l0=top["l0"], domain_lo=lo, domain_hi=hi, fluids=fluids, walls=walls,
                  gates=gates, **settings, **effects, path=str(path), text=text)
    for name, value in effects.items():
        if value is not None:
            run_scene_checks(declaration(name), scene, path)
    l0 = scene.l0
    for k, f in enumerate(fluids):
        flo, fhi = _fluid_bounds(f)
        for a in range(dim):
            if flo[a] < lo[a] or fhi[a] > hi[a]:
                raise SceneError(path, f"fluid[{k}]", f"lies outside the domain {list(lo)}..{list(hi)}")
    for k, w in enumerate(walls):
        thick = (w.layers + w.dummy_layers) * l0
        for a in range(dim):
            # a floor grows downwards only; tanks and boxes grow outwards on every side
            t_lo = thick if (w.shape != "floor" or a == dim - 1) else 0.0
            if w.lo[a] - t_lo < lo[a] - 1e-12 or (w.shape == "box" and w.hi[a] + thick > hi[a] + 1e-12):
                raise SceneError(path, f"wall[{k}]",
                                 f"with its {w.layers}+{w.dummy_layers} layers ({thick:g} m) lies outside the domain")
    for k, g in enumerate(gates):
        if min(b - a for a, b in zip(g.lo, g.hi)) < l0:
            raise SceneError(path, f"gate[{k}]", f"is thinner than l0 = {l0:g} m: no particle would be made")
        if any(g.lo[a] < lo[a] or g.hi[a] > hi[a] for a in range(dim)):
            raise SceneError(path, f"gate[{k}]", f"lies outside the domain {list(lo)}..{list(hi)}")
        if g.hi[-1] + g.stroke > hi[-1]:
            raise SceneError(path, f"gate[{k}].stroke",
                             f"lifts the block's top to {g.hi[-1] + g.stroke:g} m, above the domain's "
                             f"{hi[-1]:g} m (the block stays in the domain when it stops)")
    for k, f in enumerate(fluids):
        flo, fhi = _fluid_bounds(f)
        if min(fhi[a] - flo[a] for a in range(dim)) < l0:
            raise SceneError(path, f"fluid[{k}]", f"is thinner than l0 = {l0:g} m: no particle would be made")
        vf = f.velocity_field
        if vf is not None and vf.angle != 0.0 and dim != 2:
            # the 3D mode is the axisymmetric one about x, whose deformation signal reads it there
            raise SceneError(path, f"fluid[{k}].velocity_field.angle", "turns a 2D mode only (3D: 0)")
        if vf is not None:
            # the mode's wavelength along the surface, R the mean semi-axis (as geometry.mode_velocity)
            R = sum(f.semi_axes) / len(f.semi_axes)
            wavelength = 2 * math.pi * R / vf.mode
            if wavelength < MIN_MODE_WAVELENGTH * l0:
                n_max = math.floor(2 * math.pi * R / (MIN_MODE_WAVELENGTH * l0))
                raise SceneError(path, f"fluid[{k}].velocity_field.mode",
                                 f"mode {vf.mode} has the wavelength 2 pi R / n = {wavelength:.3g} m, below "
                                 f"{MIN_MODE_WAVELENGTH} l0 = {MIN_MODE_WAVELENGTH * l0:.3g} m: the particles "
                                 f"cannot carry it (here n <= {n_max})")

    n = estimate_particles(scene)
    if not n <= MAX_PARTICLES:
        raise SceneError(path, "l0", f"the scene would make about {n:.3g} particles, more than {MAX_PARTICLES:.0e} "
                                     f"(l0 = {l0:g} m is too small for its shapes)")
    if "\0" in scene.output.dir:
        raise SceneError(path, "output.dir", "must not contain NUL")
    return scene



# The shortest surface wave (in l0) an initial velocity_field mode may have: the
# curvature fit and the surface layer span several l0, so a shorter wavelength
# is not resolved (issue 24: 2 pi R / n >= 8 l0).
MIN_MODE_WAVELENGTH = 8

# Every rank builds the whole initial lattice; beyond this many particles a
# scene is a typo (an l0 off by orders of magnitude), not a run.
MAX_PARTICLES = 10 ** 8


def estimate_particles(scene: Scene) -> float:
    """An upper bound of the particle count from bounding boxes (cheap: nothing is built)."""
    l0, n = scene.l0, 0.0
    for f in scene.fluids:
        flo, fhi = _fluid_bounds(f)
        n += math.prod((b - a) / l0 + 2 for a, b in zip(flo, fhi))
    for w in scene.walls:
        n += math.prod((b - a) / l0 + 2 * (w.layers + w.dummy_layers) + 2 for a, b in zip(w.lo, w.hi))
    for g in scene.gates:
        n += math.prod((b - a) / l0 + 2 for a, b in zip(g.lo, g.hi))
    return n


def _fluid_bounds(f: Fluid):
    if f.shape == "rectangle":
        lo, hi = f.lo, f.hi
    else:
        lo = tuple(c - r for c, r in zip(f.center, f.semi_axes))
        hi = tuple(c + r for c, r in zip(f.center, f.semi_axes))
    if f.clip_lo is not None:
        lo = tuple(max(a, b) for a, b in zip(lo, f.clip_lo))
    if f.clip_hi is not None:
        hi = tuple(min(a, b) for a, b in zip(hi, f.clip_hi))
    return lo, hi


def set_dotted(data: dict, key: str, value) -> dict:
    """Return a copy of ``data`` with ``key`` (e.g. ``surface_tension.sigma``, or
    ``fluid[0].velocity_field.angle`` for a key of the first ``[[fluid]]``) set."""
    import copy
    import re

    out = copy.deepcopy(data)
    node = out
    parts = key.split(".")
    for p in parts[:-1]:
        item = re.fullmatch(r"(\w+)\[(\d+)\]", p)
        if item:
            blocks, k = node.get(item[1]), int(item[2])
            if not isinstance(blocks, list) or k >= len(blocks):
                raise KeyError(f"{key}: the scene has no {p}")
            node = blocks[k]
            continue
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise KeyError(f"{key}: {p} is not a table")
    node[parts[-1]] = value
    return out


def read_toml(path) -> tuple[dict, str]:
    """Read a TOML file; a missing file or a syntax error becomes a SceneError."""
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise SceneError(path, "", "no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SceneError(path, "", f"cannot read: {e}") from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as e:
        raise SceneError(path, "", f"TOML syntax error: {e}") from None


def load_scene(path, overrides: dict | None = None) -> Scene:
    """Read and validate a scene file; ``overrides`` maps dotted keys to values."""
    data, text = read_toml(path)
    for k, v in (overrides or {}).items():
        try:
            data = set_dotted(data, k, v)
        except KeyError as e:
            # a --set naming a block the scene does not have: one line, the key named
            raise SceneError(path, k, str(e.args[0]).split(": ", 1)[-1]) from None
    return parse_scene(data, str(path), text)
