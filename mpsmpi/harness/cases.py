"""Validation cases as data, and the one loop that runs them.

A :class:`Case` is a scene (with overrides) and the measure that turns its
run into records (mpsmpi.harness.records); the cases of one comparison form a
group (``droplet_oscillation`` holds one case per surface-tension model),
and ``--only GROUP`` runs a group (``--only CASE`` one case of it). Records
that compare runs (an order of convergence over three resolutions) are
``derived``: computed from the summary's records after every run. Running a case (:func:`run_case`: the run
as its own ``mpirun`` job, the scene loaded, the failed record) and the
summary (:func:`main`: ``results/validation/summary.json`` and its table)
are written here once for every case of :mod:`.validate` and
:mod:`.validate3d`.
"""
from __future__ import annotations

import argparse
import json
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from .launch import run_scene
from .records import failed_record, format_table

OUT = Path("results/validation")    # the runs and summary.json of make validate (2D and 3D)

# Model B runs with the stabilisers that keep it together (docs/journal/surface_tension.md 3.3); both of the
# study's variants: the plain calibrated pair force and its eq. (14) body-force scaling. The 2D free drops
# run them all, the 3D ones the first two (validate3d.free_drop_overrides).
POTENTIAL_STABILISERS = {"surface_tension.noise_filter": 0.3, "surface_tension.conserve_momentum": True}
SURFACE_MODELS = (
    ("csf", {"surface_tension.model": "csf"}),
    ("potential", {"surface_tension.model": "potential", **POTENTIAL_STABILISERS}),
    ("potential,scaling=ishii", {"surface_tension.model": "potential", "surface_tension.scaling": "ishii",
                                 **POTENTIAL_STABILISERS}),
)

# issue 25: the one-sided attraction balanced by MPH's compression-only pressure (mpsmpi/pressure_mph.py): kappa
# 2e4 Pa (sound speed 4.5 m/s, 7x the drop's omega R), lambda 1e-3 Pa s; of kappa = 1e4 / 2e4 / 1e5 it is
# the one that meets both period fits (docs/journal/attraction.md section 6); the gradient term in its
# moment form at the weight derived from the lattice face (gradient_weight = "stress_free", K^2 = 0.927
# in 2D, 0.810 in 3D: the face carries no normal stress, so MPH's push-only pressure need not hold it; journal section 9). The
# difference form at K^2 = 2.5 (section 8.3, a pick on these records) read mode 3 +17 %, R/l0 = 10 / 40
# +23 / +7.9 %: its face's inner layers are pushed apart at every weight and the band reorganises (9.4)
ATTRACTION_MPH = {"surface_tension.model": "attraction", "surface_tension.gradient": "moment",
                  "surface_tension.gradient_weight": "stress_free",
                  "pressure.model": "mph", "pressure.bulk_modulus": 2.0e4, "pressure.bulk_viscosity": 1.0e-3}
# the wetting records (2D wetting_spread, 3D sessile_drop_3d) on a slip wall: the records judge the equilibrium
# angle, which the wall's tangential stress does not set, while the no-slip viscous term pins a moving contact
# line (Huh & Scriven 1971; effects/viscosity.py) and held the attraction's advancing lines short of it
# (2D 30 deg at 20 ms: 48.6 deg no-slip, 33.3 slip; 3D 60 deg 65.58 against 60.61; journal/attraction.md 11.3);
# and on the MPH pressure's smooth wall (pressure.wall = "smooth": the wall in the fluid's compression by its mean
# density along the face, no wall pressure): the particle wall's compression corrugates along the wall lattice
# (91-98 % of the fluid-wall sliding barrier); with the smooth wall 2D 30 / 60 / 90 / 120 / 150 read 33.69 / 60.38 /
# 88.30 / 119.38 / 150.02 (particle wall 35.08 / 60.06 / 92.62 / 121.18 / 152.25), 3D 60 58.51, 3D 120 110.55;
# after a round-off change of the force (s24-abench) 35.08 / 60.38 / 88.22 / 119.38 / 151.97: the 30 and 150 deg
# records are known to about 2 deg (journal/attraction.md 13.7). Not a freed line: the 30 deg line stops at the
# particle wall's wetted length (74.2 l0, 120 ms), its cap sits lower; the 3D 120 deg line stops where it did
# (journal/attraction.md 13)
ATTRACTION_WETTING = {**ATTRACTION_MPH, "viscosity.wall": "slip", "pressure.wall": "smooth"}


@dataclass(frozen=True)
class Case:
    """One validation run and how it is measured.

    ``name`` is the records' ``case``: the group, then the variant in
    brackets (``wetting_spread[theta0=30,model=csf]``); ``quantity`` the
    case's main quantity, that of its one failed record when the run fails;
    ``measure(name, scene, path)`` returns the records of the run in ``path``
    (``scene`` the loaded scene with the overrides); it may raise ValueError
    when the data do not allow a measurement (a fit with too little data)."""

    name: str
    scene: str
    quantity: str
    measure: Callable
    overrides: Mapping | None = None

    @property
    def group(self) -> str:
        return self.name.split("[")[0]

    @property
    def file(self) -> str:
        """The run file's name: the group and the variant's values, the model first
        (``wetting_spread[theta0=30,model=csf]`` -> ``wetting_spread_csf_30.h5``)."""
        if "[" not in self.name:
            return f"{self.name}.h5"
        items = [s.split("=", 1) for s in self.name[len(self.group) + 1:-1].split(",")]
        items.sort(key=lambda kv: kv[0] != "model")        # stable: the others keep their order
        return "_".join([self.group] + [kv[-1] for kv in items]) + ".h5"


def run_case(case: Case, np_: int, out_dir) -> list[dict]:
    """The records of one case: its scene run on ``np_`` ranks into
    ``out_dir / case.file``, then ``case.measure``.

    One failed record of the case's main quantity instead when the run fails or
    the measure raises ValueError: one bad case must not stop the others."""
    from ..scene import load_scene

    out = Path(out_dir) / case.file
    print(f"  {case.name}: running {case.scene}", flush=True)
    rc, _, err = run_scene(case.scene, out, np_, case.overrides, extra=["--overwrite"])
    if rc:
        return [failed_record(case.name, case.quantity, err)]
    sc = load_scene(case.scene, case.overrides)
    try:
        return case.measure(case.name, sc, out)
    except ValueError as e:
        return [failed_record(case.name, case.quantity, str(e))]


def select(groups: Mapping[str, list[Case]], names) -> list[Case]:
    """The cases named by ``names``: a group's name stands for all its cases, a
    case's full name (``droplet_oscillation[model=csf,mode=2,R/l0=40]``) for itself;
    each case once, in the order named."""
    by_name = {c.name: c for group in groups.values() for c in group}
    out = []
    for n in names:
        for c in groups[n] if n in groups else [by_name[n]]:
            if c not in out:
                out.append(c)
    return out


def replace_derived(records, derived):
    """``records`` with the records every function of ``derived`` computes from
    them (``fn(records) -> list of records``: a comparison between runs, such as
    a convergence order) put in place of the earlier ones of the same case and
    quantity."""
    for fn in derived:
        extra = fn(records)
        keys = {(r["case"], r["quantity"]) for r in extra}
        records = [r for r in records if (r["case"], r["quantity"]) not in keys] + extra
    return records


def main(groups: Mapping[str, list[Case]], out_dir, argv=None, prog="python -m mpsmpi.harness.validate",
         description="run the validation scenes and compare them with their references", derived=()):
    """``--np N`` ranks per run, ``--only NAME ...`` (groups or single cases;
    default: every group): run the cases, merge their records into
    ``out_dir/summary.json`` (the records of the cases not run are kept), add
    the ``derived`` records (:func:`replace_derived`) and print the table."""
    p = argparse.ArgumentParser(prog=prog, description=description)
    p.add_argument("--np", type=int, default=2, help="MPI ranks per run")
    p.add_argument("--only", nargs="*", help=f"groups or single cases (the full case name, quoted) to run "
                                             f"(default all groups: {', '.join(groups)})")
    args = p.parse_args(argv)
    names = args.only or list(groups)
    known = {c.name for group in groups.values() for c in group}
    unknown = [n for n in names if n not in groups and n not in known]
    if unknown:
        p.error(f"unknown case(s) {', '.join(unknown)}; known: {', '.join(groups)}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = out_dir / "summary.json"
    chosen = select(groups, names)
    new = []
    for case in chosen:
        print(f"validate: {case.name} ...", flush=True)
        new += run_case(case, args.np, out_dir)
    # the kept records are read only now: another --only run may have written its own meanwhile
    old = json.loads(summary.read_text()) if summary.exists() and args.only else []
    run_groups = {n for n in names if n in groups}
    run_names = {c.name for c in chosen}
    records = [r for r in old if r["case"].split("[")[0] not in run_groups and r["case"] not in run_names] + new
    records = replace_derived(records, derived)
    tmp = summary.with_suffix(f".json.{os.getpid()}.part")
    tmp.write_text(json.dumps(records, indent=1))
    tmp.replace(summary)
    print(format_table(records))
    for r in records:
        if r.get("note"):
            print(f"note: {r['case']}: {r['note']}")
    failed = [r for r in records if r["passed"] is False]
    print(f"\n{len(records)} records, {sum(r['passed'] is True for r in records)} within target, "
          f"{len(failed)} outside target -> {summary}")
    return 0
