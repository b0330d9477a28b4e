"""Study campaigns: one base scene swept over parameters, one ``mpirun`` job per point
(or several points per job: ``--batch N``, :mod:`mpsmpi.harness.batch`).

A campaign file ``jobs/studies/<name>.toml``::

    base = "jobs/dam_break.toml"    # the scene, relative to the repository root
    analysis = "dam_break"          # oscillation | contact_angle | dam_break | solver | hydrostatic
    np = 2                          # MPI ranks per run (default 2)
    timeout = 3600                  # seconds per run before it is killed (default 4 h)
    description = "..."             # one line for the report (optional)

    [axes]                          # Cartesian product of the lists, in file order
    l0 = [0.008, 0.004]
    "pressure.petsc_options.pc_type" = ["hypre", "jacobi"]   # any dotted scene key
    np = [1, 2]                     # special: the rank count is an axis too
    base = ["jobs/a.toml", "jobs/b.toml"]   # special: the scene itself is an axis too

    [set]                           # fixed overrides of every point
    "time.t_end" = 0.15

    [quick]                         # QUICK=1: replaces axes (or points), set, timeout, np
    axes = { l0 = [0.01] }
    set = { "time.t_end" = 0.05 }
    np = 1                          # tiny quick runs are often faster on one rank

The ``base`` axis (or a ``base`` key of a point) replaces the top-level base
scene of its points: for scenes that differ in more than dotted keys can
reach (the fluids are an array of tables), e.g. one scene per drop mode. Its
values are scene paths like the top-level ``base``; in a point id the file's
stem stands for it (``base=droplet_mode3_l0=0.0001``).

Instead of ``[axes]``, ``[[points]]`` lists the points explicitly, one table of
overrides each. Dotted keys may be quoted (``"a.b" = 1``) or written as TOML
nested tables (``a.b = 1``): both mean the scene key ``a.b``.

A point's id is built from its swept parameters only, ``key=value`` joined by
``_`` (``l0=0.004_pc_type=jacobi``), with each key shortened to its last
dotted component unless two keys of the study share it. Values are written
as Python's shortest round-trip repr (``1e-10``, ``6.6667e-5``), so an id does
not change when other levels are added to an axis. The run of a point is
``<out>/<id>.h5`` (``<out>`` = ``results/studies/<name>``, or ``.../quick``
for the QUICK variant, whose points differ in ``[set]`` but may share ids).

A point is *done* when ``<id>.h5`` exists with root attribute ``status =
"complete"`` (the writer renames ``<id>.h5.part`` only on success, so a
half-written file never counts). Anything else is re-run: from its checkpoint
``<id>.ckpt.h5`` (``mpsmpi run --resume``) when the solver offers it and the
run was interrupted (its ``.part`` still says ``running``, or a full disk
stopped it), else from the start (a run that diverged or whose pressure
solve failed would fail again from its checkpoint). ``status.json`` in ``<out>`` records
every point's id, params, scene file (``base``), state (done / failed / pending), reason and job wall
seconds; it is rewritten after each point, so a crash of the driver itself
loses nothing. Changing ``[set]`` or the base scene does not change the ids:
delete ``<out>`` to redo a study from scratch.
"""
from __future__ import annotations

import argparse
import datetime
import itertools
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .launch import MPI_ENV, batch_command, read_events, run_arguments, run_command
from ..scene import SceneError, load_scene, read_toml

REPO_ROOT = Path(__file__).resolve().parents[2]
STUDY_DIR = "jobs/studies"
RESULTS_DIR = "results/studies"
ANALYSES = ("oscillation", "contact_angle", "dam_break", "solver", "hydrostatic")
RANKS_KEY = "np"                 # pseudo-parameter: the MPI rank count of a point, not a scene key
BASE_KEY = "base"                # pseudo-parameter: the scene file of a point, not a scene key
PSEUDO_KEYS = (RANKS_KEY, BASE_KEY)
DEFAULT_TIMEOUT = 4 * 3600.0     # s; a run beyond it is killed and reported failed
DONE, FAILED, PENDING = "done", "failed", "pending"
_TOP_KEYS = ("name", "description", "base", "analysis", "np", "timeout", "axes", "points", "set", "quick")
_QUICK_KEYS = ("axes", "points", "set", "timeout", "np")
_ID_CHARS = re.compile(r"[^A-Za-z0-9._+\-,]")


class CampaignError(SceneError):
    """A campaign file is malformed; one line ``file: key: reason`` like a scene error."""


@dataclass(frozen=True)
class Point:
    """One run of a study.

    ``params`` are the swept parameters (dotted key -> value, axis order,
    ``np`` and ``base`` included if they are swept); ``overrides`` are the scene
    overrides passed to ``mpsmpi run --set`` (params without ``np`` and ``base``,
    plus ``[set]``); ``np`` the rank count or None for the campaign's default;
    ``base`` the point's scene file (absolute) or None for the campaign's base;
    ``invalid`` is why the point's scene does not load ('' when it does).
    """

    id: str
    params: dict = field(hash=False)
    overrides: dict = field(hash=False)
    np: int | None = None
    invalid: str = ""
    base: Path | None = None


@dataclass(frozen=True)
class Campaign:
    name: str
    path: str
    base: Path                  # absolute path of the base scene
    analysis: str
    np: int
    points: tuple
    axes: tuple = ()            # ((dotted key, (values...)), ...) for a product study, () for explicit points
    fixed: dict = field(default_factory=dict, hash=False)
    quick: bool = False
    timeout: float = DEFAULT_TIMEOUT
    description: str = ""

    def scene_of(self, point: Point) -> Path:
        """The scene file ``point`` runs: its own ``base`` if swept, else the campaign's."""
        return point.base or self.base

    def out_dir(self, results: str | os.PathLike = RESULTS_DIR) -> Path:
        """``results/studies/<name>`` (``.../quick`` for the QUICK variant)."""
        d = Path(results) / self.name
        return d / "quick" if self.quick else d


# ----------------------------------------------------------------------------- reading


def _flatten(table: dict, prefix: str = "") -> dict:
    """Nested TOML tables -> dotted keys (``{a: {b: 1}}`` -> ``{"a.b": 1}``)."""
    out = {}
    for k, v in table.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            out.update(_flatten(v, key))
        else:
            out[key] = v
    return out


def _check_value(path, key, v, ranks=False, scene=False):
    """Values must survive ``--set key=<TOML>`` and a file name: scalars or lists of scalars;
    a ``base`` value (``scene``) must name a scene file."""
    if scene:
        if not isinstance(v, str) or not v:
            raise CampaignError(path, key, f"a base must be a scene file path, got {v!r}")
        if not resolve_base(v).is_file():
            raise CampaignError(path, key, f"no such scene file {v!r} (looked at {resolve_base(v)})")
        return
    scalar = (bool, int, float, str)
    ok = isinstance(v, scalar) or (isinstance(v, list) and all(isinstance(x, scalar) for x in v))
    if not ok:
        raise CampaignError(path, key, f"values must be numbers, strings, booleans or lists of them, got {v!r}")
    if isinstance(v, float) and not math.isfinite(v):
        raise CampaignError(path, key, f"must be finite, got {v!r}")
    if ranks and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
        raise CampaignError(path, key, f"the rank count must be an integer >= 1, got {v!r}")


def _axes(path, prefix, table):
    if not isinstance(table, dict):
        raise CampaignError(path, prefix, "must be a table of lists ([axes])")
    axes = []
    for key, values in _flatten(table).items():
        k = f"{prefix}.{key}"
        if not isinstance(values, list) or not values:
            raise CampaignError(path, k, f"must be a non-empty list of values, got {values!r}")
        for v in values:
            _check_value(path, k, v, ranks=key == RANKS_KEY, scene=key == BASE_KEY)
        axes.append((key, tuple(values)))
    if not axes:
        raise CampaignError(path, prefix, "has no axis")
    return tuple(axes)


def _points(path, prefix, items):
    if isinstance(items, dict):
        items = [items]
    if not isinstance(items, list) or not items or not all(isinstance(p, dict) for p in items):
        raise CampaignError(path, prefix, "must be a non-empty array of tables ([[points]])")
    out = []
    for k, item in enumerate(items):
        flat = _flatten(item)
        for key, v in flat.items():
            _check_value(path, f"{prefix}[{k}].{key}", v, ranks=key == RANKS_KEY, scene=key == BASE_KEY)
        out.append(flat)
    return out


def _fixed(path, prefix, table):
    if not isinstance(table, dict):
        raise CampaignError(path, prefix, "must be a table of overrides")
    flat = _flatten(table)
    for key, v in flat.items():
        if key in PSEUDO_KEYS:
            raise CampaignError(path, f"{prefix}.{key}", f"set the {'rank count' if key == RANKS_KEY else 'scene'} "
                                                         f"with the top-level {key}")
        _check_value(path, f"{prefix}.{key}", v)
    return flat


def short_names(keys) -> dict:
    """Shortest unambiguous dotted suffix of each key (``pressure.rtol`` -> ``rtol``)."""
    keys = list(dict.fromkeys(keys))
    out = {}
    for key in keys:
        parts = key.split(".")
        for n in range(1, len(parts) + 1):
            suffix = ".".join(parts[-n:])
            clash = [o for o in keys if o != key and (o == suffix or o.endswith("." + suffix))]
            if not clash:
                break
        out[key] = suffix
    return out


def format_value(v) -> str:
    """A parameter value as it appears in a point id (stable, file-name safe)."""
    if isinstance(v, bool):
        s = "true" if v else "false"
    elif isinstance(v, int):
        s = str(v)
    elif isinstance(v, float):
        # shortest round-trip repr: 0.0001 -> "0.0001", 6.6667e-05 -> "6.6667e-5"
        s = repr(v)
        s = s[:-2] if s.endswith(".0") else s
        s = re.sub(r"e([+-])0*(\d)", lambda m: "e" + ("-" if m.group(1) == "-" else "") + m.group(2), s)
    elif isinstance(v, list):
        s = ",".join(format_value(x) for x in v)
    else:
        s = str(v)
    return _ID_CHARS.sub("-", s) or "-"


def point_id(params: dict, names: dict) -> str:
    """``key=value`` pairs joined by ``_``, keys shortened by ``names`` (a ``base`` value by its
    file's stem); ``base`` for no parameters."""
    if not params:
        return "base"
    return "_".join(f"{_ID_CHARS.sub('-', names[k])}={format_value(Path(v).stem if k == BASE_KEY else v)}"
                    for k, v in params.items())


def expand(axes=(), points=()) -> list[dict]:
    """Parameter dicts of a study: the Cartesian product of ``axes`` or the explicit ``points``."""
    if axes:
        keys = [k for k, _ in axes]
        return [dict(zip(keys, combo)) for combo in itertools.product(*(vals for _, vals in axes))]
    return [dict(p) for p in points]


def resolve_base(base: str, root: Path = REPO_ROOT) -> Path:
    """The base scene path: absolute as given, else relative to the repository root."""
    p = Path(base)
    return p if p.is_absolute() else root / p


def load_campaign(path, quick: bool = False, validate: bool = True) -> Campaign:
    """Read and check a campaign file; with ``validate`` each point's scene is loaded
    (``load_scene(base, overrides)``) and a failure recorded as the point's ``invalid``
    reason — a bad point does not make the campaign unreadable."""
    data, _ = read_toml(path)
    path = str(path)
    extra = sorted(set(data) - set(_TOP_KEYS))
    if extra:
        raise CampaignError(path, extra[0], f"unknown key (expected {', '.join(_TOP_KEYS)})")
    name = data.get("name", Path(path).stem)
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9._+-]+", name):
        raise CampaignError(path, "name", f"must be a non-empty file-name-safe string, got {name!r}")
    base = data.get("base")
    if not isinstance(base, str) or not base:
        raise CampaignError(path, "base", "is required: the scene file, relative to the repository root")
    base_path = resolve_base(base)
    if not base_path.is_file():
        raise CampaignError(path, "base", f"no such scene file {base!r} (looked at {base_path})")
    analysis = data.get("analysis")
    if analysis not in ANALYSES:
        raise CampaignError(path, "analysis", f"must be one of {', '.join(map(repr, ANALYSES))}, got {analysis!r}")
    q = data.get("quick", {})
    if not isinstance(q, dict):
        raise CampaignError(path, "quick", "must be a table")
    bad = sorted(set(q) - set(_QUICK_KEYS))
    if bad:
        raise CampaignError(path, f"quick.{bad[0]}", f"unknown key (expected {', '.join(_QUICK_KEYS)})")
    np_ = data.get("np", 2)
    np_key = "np"
    if quick and "np" in q:
        np_, np_key = q["np"], "quick.np"   # tiny quick runs are often faster on one rank
    if isinstance(np_, bool) or not isinstance(np_, int) or np_ < 1:
        raise CampaignError(path, np_key, f"must be an integer >= 1, got {np_!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise CampaignError(path, "description", f"must be a string, got {description!r}")

    spec = {k: data[k] for k in ("axes", "points", "set", "timeout") if k in data}
    prefix = {k: k for k in spec}
    if quick:
        if "axes" in q or "points" in q:  # a quick sweep replaces the full one, whichever form
            spec.pop("axes", None), spec.pop("points", None)
        for k, v in q.items():
            if k != "np":
                spec[k], prefix[k] = v, f"quick.{k}"

    timeout = spec.get("timeout", DEFAULT_TIMEOUT)
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not timeout > 0:
        raise CampaignError(path, prefix.get("timeout", "timeout"), f"must be a number of seconds > 0, got {timeout!r}")
    if "axes" in spec and "points" in spec:
        raise CampaignError(path, prefix["points"], "give either [axes] (a product) or [[points]], not both")
    if "axes" not in spec and "points" not in spec:
        raise CampaignError(path, "axes", "is required (or [[points]])")
    axes = _axes(path, prefix["axes"], spec["axes"]) if "axes" in spec else ()
    explicit = _points(path, prefix["points"], spec["points"]) if "points" in spec else ()
    fixed = _fixed(path, prefix["set"], spec["set"]) if "set" in spec else {}
    where = prefix["axes"] if axes else prefix["points"]
    for key in fixed:
        if any(key == k for k, _ in axes) or any(key in p for p in explicit):
            raise CampaignError(path, f"{prefix['set']}.{key}", f"is also swept in {where}")

    combos = expand(axes, explicit)
    names = short_names(k for c in combos for k in c)
    points, seen = [], {}
    for k, params in enumerate(combos):
        pid = point_id(params, names)
        if len(pid) > 200:
            raise CampaignError(path, where, f"point id {pid[:40]!r}... is too long for a file name")
        if pid in seen:
            raise CampaignError(path, where, f"points {seen[pid]} and {k} have the same id {pid!r}")
        seen[pid] = k
        overrides = {kk: v for kk, v in params.items() if kk not in PSEUDO_KEYS}
        overrides.update(fixed)
        scene = resolve_base(params[BASE_KEY]) if BASE_KEY in params else None
        invalid = _scene_problem(scene or base_path, overrides) if validate else ""
        points.append(Point(pid, params, overrides, params.get(RANKS_KEY), invalid, scene))
    return Campaign(name=name, path=path, base=base_path, analysis=analysis, np=np_, points=tuple(points),
                    axes=axes, fixed=fixed, quick=quick, timeout=float(timeout), description=description)


def _scene_problem(base, overrides) -> str:
    """Why ``base`` with ``overrides`` is not a valid scene, or ''."""
    try:
        load_scene(base, overrides)
    except SceneError as e:
        # every point shares the base file: the key and the reason say it all
        return f"{e.key}: {e.reason}" if e.key else e.reason
    except (KeyError, ValueError, TypeError) as e:   # e.g. a dotted key through a non-table
        return str(e).strip("'\"")
    return ""


def find_campaign(name_or_path) -> Path:
    """A campaign file from its path or its study name (``jobs/studies/<name>.toml``)."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return p
    return REPO_ROOT / STUDY_DIR / f"{name_or_path}.toml"


# ----------------------------------------------------------------------------- state


def run_file(out_dir, point: Point) -> Path:
    return Path(out_dir) / f"{point.id}.h5"


def file_status(path) -> tuple | None:
    """(status, reason, t_end) of a run file's root attributes; None if unreadable."""
    import h5py

    try:
        with h5py.File(path, "r", locking=False) as f:
            a = f.attrs
            dec = lambda v: v.decode() if isinstance(v, bytes) else v  # noqa: E731
            return str(dec(a.get("status", ""))), str(dec(a.get("reason", ""))), a.get("t_end")
    except (OSError, KeyError):
        return None


def point_state(out_dir, point: Point, previous: dict | None = None) -> tuple[str, str]:
    """(state, reason) of a point from what is on disk (and the last status.json record).

    done: ``<id>.h5`` complete; failed: invalid scene, a ``.part`` the run marked
    failed, or the last attempt failed without leaving a file; else pending.
    """
    if point.invalid:
        return FAILED, point.invalid
    out = run_file(out_dir, point)
    if out.exists():
        st = file_status(out)
        if st and st[0] == "complete":
            return DONE, ""
        return PENDING, f"{out.name} is not a complete run (status {st[0] if st else 'unreadable'!r})"
    part = out.with_name(out.name + ".part")
    if part.exists():
        st = file_status(part)
        if st and st[0] == "failed":
            return FAILED, _shorten(st[1]) if st[1] else "run failed"
        return PENDING, "interrupted (a partial .part file exists)"
    if previous and previous.get("state") == FAILED:
        return FAILED, previous.get("reason", "")
    return PENDING, ""


def read_status(out_dir) -> dict:
    """``status.json`` of a study's output folder ({} if there is none yet)."""
    p = Path(out_dir) / "status.json"
    try:
        return json.loads(p.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


def write_status(out_dir, campaign: Campaign, records: list[dict]) -> Path:
    """Write ``status.json`` atomically: the study's description and one record per point."""
    p = Path(out_dir) / "status.json"
    doc = {
        "study": campaign.name, "campaign": campaign.path, "base": str(campaign.base),
        "analysis": campaign.analysis, "quick": campaign.quick, "np": campaign.np,
        "description": campaign.description,
        "axes": [[k, list(v)] for k, v in campaign.axes] if campaign.axes else None,
        "set": campaign.fixed,
        "updated": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "points": records,
    }
    tmp = p.with_name("status.json.part")
    tmp.write_text(json.dumps(doc, indent=1))
    tmp.replace(p)
    return p


def _record(point, state, reason, wall_s, np_, out_dir, scene):
    return {"id": point.id, "params": point.params, "overrides": point.overrides, "np": np_, "state": state,
            "reason": reason, "wall_s": wall_s, "file": str(run_file(out_dir, point)), "base": str(scene)}


# ----------------------------------------------------------------------------- running


def checkpoint_file(out) -> Path:
    """The checkpoint beside a run file (mpsmpi.checkpoint): ``x.h5`` -> ``x.ckpt.h5``."""
    out = Path(out)
    return out.with_name(out.name[:-3] + ".ckpt.h5" if out.name.endswith(".h5") else out.name + ".ckpt.h5")


def supports_resume() -> bool:
    """Whether ``mpsmpi run`` offers ``--resume`` (checkpoint restart)."""
    r = subprocess.run([sys.executable, "-m", "mpsmpi", "run", "--help"], capture_output=True, text=True)
    return "--resume" in r.stdout


def _kill_group(proc):
    """Stop an mpirun job and its ranks: SIGTERM to its process group, SIGKILL after 10 s."""
    for sig, wait in ((signal.SIGTERM, 10.0), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


def _shorten(text: str, n: int = 300) -> str:
    """One line of at most ~n characters; PETSc's traces put the cause at the end, so keep both ends."""
    text = " ".join(text.split())
    return text if len(text) <= n else f"{text[: n // 3]} ... {text[-(2 * n) // 3:]}"


def _failure_reason(log_text: str, part: Path, rc) -> str:
    """The run's own one-line error if it printed one, else the .part's reason, else the exit code."""
    lines = [ln.strip() for ln in log_text.splitlines() if ln.strip()]
    for ln in reversed(lines):
        if ln.startswith("error:"):
            return _shorten(ln[len("error:"):])
    st = file_status(part) if part.exists() else None
    if st and st[1]:
        return _shorten(st[1])
    tail = lines[-1] if lines else "no output"
    return _shorten(f"exit code {rc}: {tail}")


def _run_extra(out: Path, resume: bool) -> list[str]:
    """``--resume`` for a run that was interrupted and left a checkpoint, else ``--overwrite``."""
    part = out.with_name(out.name + ".part")
    st = file_status(part) if part.exists() else None
    # A killed run (its .part still says "running") or one stopped by a full disk resumes from
    # its checkpoint; a run that diverged or whose solver failed would fail again from there,
    # so it starts afresh.
    interrupted = st is not None and (st[0] == "running" or (st[0] == "failed" and st[1].startswith("OutputError")))
    return ["--resume"] if resume and interrupted and checkpoint_file(out).exists() else ["--overwrite"]


def _job_env() -> dict:
    # a child mpirun must not believe it runs inside an MPI job this process inherited
    # (e.g. from a test runner that initialised MPI): same rule as mpsmpi.harness.launch
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_", "PMIX_", "PRTE_"))}
    env.update(MPI_ENV)
    return env


def _outcome(out_dir, point: Point, rc, log: Path) -> tuple[str, str]:
    """(state, reason) of a point whose run returned ``rc``, its output in ``log``."""
    state, _ = point_state(out_dir, point)
    if rc == 0 and state == DONE:
        return DONE, ""
    out = run_file(out_dir, point)
    return FAILED, _failure_reason(log.read_text(), out.with_name(out.name + ".part"), rc)


def run_point(campaign: Campaign, point: Point, out_dir, np_: int, resume: bool, append_log: bool = False):
    """Run one point as its own job; returns (state, reason, job wall seconds).

    Output goes to ``<id>.log`` (after what is there with ``append_log``: a
    batch job's attempt). The job runs in its own process group so a timeout
    or Ctrl-C stops mpirun *and* its ranks.
    """
    out = run_file(out_dir, point)
    cmd = run_command(campaign.scene_of(point), out, np_, point.overrides, _run_extra(out, resume))
    log = out.with_suffix(".log")
    t0 = time.perf_counter()
    with open(log, "a" if append_log else "w") as lf:
        lf.write("$ " + " ".join(cmd) + "\n")
        lf.flush()
        proc = subprocess.Popen(cmd, stdout=lf, stderr=subprocess.STDOUT, env=_job_env(), start_new_session=True)
        try:
            rc = proc.wait(timeout=campaign.timeout)
        except subprocess.TimeoutExpired:
            _kill_group(proc)
            return FAILED, f"timed out after {campaign.timeout:g} s (killed)", time.perf_counter() - t0
        except BaseException:
            _kill_group(proc)
            raise
    return (*_outcome(out_dir, point, rc, log), time.perf_counter() - t0)


BATCH_POLL_S = 0.5   # how often the driver reads a batch job's events


def run_batch(campaign: Campaign, points, out_dir, np_: int, resume: bool, on_end=lambda point, result: None,
              stream=sys.stdout):
    """Run ``points`` one after another in one job (:mod:`mpsmpi.harness.batch`): the start-up once.

    Returns {point id: (state, reason, wall seconds)} for the points the job
    ended (each point's wall is its own run's, inside the job) or timed out;
    a point missing from it was not run to its end (the job died or was
    killed while it ran or before) and is the caller's to run again.
    ``on_end(point, result)`` is called as each point ends. The job is killed
    when a point runs longer than the campaign's timeout (that point is
    reported timed out) or when it writes no event for that long before its
    first point or after one ends (a job hung in its start-up or its exit).
    """
    out_dir = Path(out_dir)
    # one events file per job: an earlier driver's job that is still running cannot write into this one's
    stem = f"batch-{os.getpid()}-{time.time_ns()}"
    jobs_file, results = out_dir / f"{stem}.json", out_dir / f"{stem}.jsonl"
    by_id = {p.id: p for p in points}
    jobs = []
    for p in points:
        out = run_file(out_dir, p)
        args = run_arguments(campaign.scene_of(p), out, p.overrides, _run_extra(out, resume))
        log = out.with_suffix(".log")
        log.write_text(f"$ (one of {len(points)} points of a batch job) mpsmpi {' '.join(args)}\n")
        jobs.append({"id": p.id, "args": args, "log": str(log)})
    jobs_file.write_text(json.dumps({"results": str(results), "points": jobs}, indent=1))
    cmd = batch_command(jobs_file, np_)
    done: dict = {}
    try:
        with open(out_dir / "batch.log", "a") as lf:   # the jobs' own output (each point's is in its log)
            lf.write("$ " + " ".join(cmd) + "\n")
            lf.flush()
            proc = subprocess.Popen(cmd, stdout=lf, stderr=subprocess.STDOUT, env=_job_env(), start_new_session=True)
            try:
                t_job = time.time()
                while True:
                    finished = proc.poll() is not None
                    running, last = None, t_job
                    for ev in read_events(results):
                        p = by_id.get(ev.get("id"))
                        if p is None:
                            continue
                        last = max(last, ev.get("time", last))
                        if ev["event"] == "start":
                            running = (p, ev["time"])
                        elif p.id not in done:
                            done[p.id] = (*_outcome(out_dir, p, ev["rc"], run_file(out_dir, p).with_suffix(".log")),
                                          ev["wall_s"])
                            on_end(p, done[p.id])
                    if finished:
                        rc = proc.returncode
                        break
                    if running and running[0].id in done:
                        running = None
                    if time.time() - (running[1] if running else last) > campaign.timeout:
                        _kill_group(proc)
                        rc = "killed"
                        if running:
                            done[running[0].id] = (FAILED, f"timed out after {campaign.timeout:g} s (killed)",
                                                   time.time() - running[1])
                            on_end(running[0], done[running[0].id])
                        break
                    time.sleep(BATCH_POLL_S)
            except BaseException:
                _kill_group(proc)
                raise
    finally:
        jobs_file.unlink(missing_ok=True)
        results.unlink(missing_ok=True)
    left = [p.id for p in points if p.id not in done]
    if left:
        print(f"the batch job ended (exit {rc}) before {len(left)} of its points ended: {', '.join(left)} "
              f"(see {out_dir / 'batch.log'}); they run as jobs of their own", file=stream, flush=True)
    return done


def _states(campaign, out_dir):
    previous = {r["id"]: r for r in read_status(out_dir).get("points", [])}
    return [(p, *point_state(out_dir, p, previous.get(p.id)), previous.get(p.id, {})) for p in campaign.points]


def list_points(campaign: Campaign, out_dir, np_: int, stream=sys.stdout) -> dict:
    """Print every point with its state; returns the counts per state. Runs nothing."""
    rows = _states(campaign, out_dir)
    print(f"study {campaign.name}{' (quick)' if campaign.quick else ''}: {len(rows)} points, "
          f"base {campaign.base.name}, analysis {campaign.analysis} -> {out_dir}", file=stream)
    width = max(len(p.id) for p, *_ in rows)
    for k, (p, state, reason, prev) in enumerate(rows, 1):
        wall = prev.get("wall_s")
        wall = f"{wall:8.1f} s" if state == DONE and isinstance(wall, (int, float)) else " " * 10
        print(f"  {k:3d}/{len(rows)}  {state:7s}  np={p.np or np_:<2d} {p.id:{width}s} {wall}"
              f"{'  ' + reason if reason else ''}", file=stream)
    counts = {s: sum(r[1] == s for r in rows) for s in (DONE, FAILED, PENDING)}
    print(f"{counts[DONE]} done, {counts[FAILED]} failed, {counts[PENDING]} pending", file=stream)
    return counts


def _batches(todo, size: int):
    """``todo`` [(k, point, ranks)] as jobs of at most ``size`` points of one rank count, in the
    order of each count's first point (the points of a count keep their order)."""
    if size == 1:
        return [[item] for item in todo]      # one job per point, in the study's order
    by_ranks: dict = {}
    for item in todo:
        by_ranks.setdefault(item[2], []).append(item)
    return [items[i:i + size] for items in by_ranks.values() for i in range(0, len(items), size)]


def run_campaign(campaign: Campaign, out_dir, np_: int, stream=sys.stdout, batch: int = 1) -> int:
    """Run every point that is not done; returns 0 if all are done, 1 if any failed.

    ``batch`` > 1 runs up to that many pending points of one rank count in one
    job (:func:`run_batch`), the rank counts one after another; a point such a
    job did not end is run again as its own job.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = _states(campaign, out_dir)
    resume = any(s != DONE for _, s, _, _ in rows) and supports_resume()
    records = []
    for p, state, reason, prev in rows:
        # a done point keeps the job time of the attempt that made it
        rec_wall = prev.get("wall_s") if state == DONE else None
        records.append(_record(p, state if state != FAILED or p.invalid else PENDING,
                               reason, rec_wall, p.np or np_, out_dir, campaign.scene_of(p)))
    write_status(out_dir, campaign, records)
    n = len(rows)
    print(f"study {campaign.name}{' (quick)' if campaign.quick else ''}: {n} points, "
          f"{sum(s == DONE for _, s, _, _ in rows)} done -> {out_dir}", file=stream, flush=True)
    todo = []
    for k, (p, state, reason, _) in enumerate(rows):
        tag = f"[{k + 1}/{n}] {p.id}"
        if state == DONE:
            print(f"{tag}: done, skipped", file=stream, flush=True)
        elif p.invalid:
            print(f"{tag}: failed (invalid scene): {p.invalid}", file=stream, flush=True)
        else:
            todo.append((k, p, p.np or np_))
    index = {p.id: k for k, p, _ in todo}

    def finish(p, result):
        k = index[p.id]
        state, reason, wall = result
        records[k].update(state=state, reason=reason, wall_s=round(wall, 3))
        write_status(out_dir, campaign, records)
        print(f"[{k + 1}/{n}] {p.id}: {'ok' if state == DONE else 'FAILED'} in {wall:.1f} s"
              f"{': ' + reason if reason else ''}", file=stream, flush=True)

    running = []
    try:
        for chunk in _batches(todo, max(1, batch)):
            running[:] = [k for k, _, _ in chunk]
            ended = {}
            if len(chunk) > 1:
                print(f"{len(chunk)} points in one job on {chunk[0][2]} rank(s): "
                      f"{', '.join(p.id for _, p, _ in chunk)} ...", file=stream, flush=True)
                ended = run_batch(campaign, [p for _, p, _ in chunk], out_dir, chunk[0][2], resume, finish, stream)
            for k, p, ranks in chunk:
                if p.id in ended:
                    continue
                print(f"[{k + 1}/{n}] {p.id}: running on {ranks} rank(s) ...", file=stream, flush=True)
                finish(p, run_point(campaign, p, out_dir, ranks, resume, append_log=len(chunk) > 1))
    except KeyboardInterrupt:
        for k in running:
            if records[k]["state"] == PENDING:
                records[k]["reason"] = "interrupted (Ctrl-C)"
        write_status(out_dir, campaign, records)
        raise
    failed = [r for r in records if r["state"] == FAILED]
    done = sum(r["state"] == DONE for r in records)
    print(f"study {campaign.name}: {done}/{n} done, {len(failed)} failed -> {out_dir / 'status.json'}",
          file=stream, flush=True)
    for r in failed:
        print(f"  failed {r['id']}: {r['reason']}", file=stream)
    return 1 if failed else 0


# ----------------------------------------------------------------------------- command line


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("campaign", help="campaign file (jobs/studies/<name>.toml) or study name")
    p.add_argument("--list", action="store_true", help="print the points and their state, run nothing")
    p.add_argument("--np", type=int, default=None, help="MPI ranks per run (default: the file's np)")
    p.add_argument("--quick", action="store_true", help="the file's [quick] variant (coarse, short)")
    p.add_argument("--out", default=None, help=f"output folder (default {RESULTS_DIR}/<name>[/quick])")
    p.add_argument("--timeout", type=float, default=None, help="seconds per run (default: the file's timeout)")
    p.add_argument("--batch", type=int, default=1, metavar="N",
                   help="run up to N points of one rank count in one job, paying the start-up "
                        "once (default 1: one job per point)")


def command(args) -> int:
    """``mpsmpi campaign``: exit 0 all points done, 1 some failed, 2 a bad campaign file."""
    try:
        c = load_campaign(find_campaign(args.campaign), quick=args.quick)
    except SceneError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.np is not None and args.np < 1:
        print(f"error: --np must be >= 1, got {args.np}", file=sys.stderr)
        return 2
    if args.batch < 1:
        print(f"error: --batch must be >= 1, got {args.batch}", file=sys.stderr)
        return 2
    if args.timeout is not None:
        from dataclasses import replace

        c = replace(c, timeout=args.timeout)
    np_ = args.np or c.np
    out = Path(args.out) if args.out else c.out_dir()
    if args.list:
        list_points(c, out, np_)
        return 0
    return run_campaign(c, out, np_, batch=args.batch)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m mpsmpi.harness.campaign", description=__doc__.splitlines()[0])
    add_arguments(p)
    return command(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
