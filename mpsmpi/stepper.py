"""One semi-implicit MPS step composed of exactly the scene's effects.

Per step (SPEC.md, "Semi-implicit step"; Koshizuka & Oka 1996):

1. migrate particles to their slab or box, put them in (cell, id) order (memory
   locality; the order depends on the state only), build the halo, one
   neighbour list at r^n (radius = largest interaction radius + skin; it
   serves every stage);
2. explicit:  u* = u + dt sum_effects a_e(r^n),  r* = r + dt u*   (fluid only);
3. PND n* at r*; free surface where n* < beta n0 (optionally with the
   neighbour-count test, and with ``[surface] beta_leave`` a hysteresis on
   the last step's flags: mpsmpi/free_surface.py; an effect's
   ``extend_surface(state, surface)`` may add particles, e.g. the contact
   line's with ``[wetting] line_particle``); PPE over non-surface
   fluid and wall particles;
4. u^{n+1} = u* - dt/rho <grad P>  (min-pressure shift; where an effect set
   surface pressures, that effect's ``pressure_gradient(state, surface,
   grad)`` takes it), r^{n+1} = r* + dt (u^{n+1} - u*);
5. corrections (collision, shifting, filters), diagnostics.

The kinetic energy each stage adds (J; J/m per unit depth in 2D), summed over
the ranks, is recorded every step as ``work_explicit`` (stage 2: the
effects' accelerations), ``work_pressure`` (stage 4, including the
quadratic term m |du|^2 / 2) and ``work_corrections`` (stage 5); they add up
to the step's change of ``kinetic_energy``. An energy budget read from them
located where the hard cases gain energy (docs/journal/stability.md 12.2-12.3).

The stepper knows no physics beyond this skeleton: effects come from
``mpsmpi.effects.build_effects``, which constructs only those the scene names.
Each stage is a method timed by ``with self.stage(name)`` (``time_<name>``);
what a stage leaves for the later ones is declared in ``StepState``; a
branch that guards a collective reads a value of the ``Reducer``, the same
on every rank.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from mpi4py import MPI

from .context import Context
from .effects import build_effects
from .free_surface import surface_test
from .geometry import build_particles
from .kernels import DUMMY, FLUID, MASK_ALL, MASK_FLUID_WALL, WALL
from .kernels.advance import explicit_update, pressure_update
from .kernels.neighbours import build_neighbour_list, cell_order, filtered_list
from .kernels.ppe_rows import number_rows, rhs_and_guess, system_rows
from .kernels.operators import gradient_scalar_rows, number_density
from .kernels.statistics import max_displacement2, max_fluid_speed2, step_statistics
from .moving_wall import MovingWalls
from .parallel.halo import HaloPlan, migrate
from .parallel.reducer import Reducer
from .parallel.decomposition import build_decomposition
from .particles import Particles
from .pressure_anchoring import unanchored_rows
from .pressure_model import pressure_model
from .ppe_source import ppe_source
from .pressure_poisson import PressureSolver, assemble_csr
from .stage_timer import StageTimer
from .step_state import StepState

END_STEPS = 10   # the run's last steps are made equal over this many (time_step)

__all__ = ["DivergenceError", "END_STEPS", "Simulation", "StepState", "min_shift_pressure_gradient"]


class PressureSystem(NamedTuple):
    """One step's PPE on this rank."""
    in_system: np.ndarray   # owned particles whose pressure is solved for
    rows: np.ndarray        # owned particles with a PPE row (identity rows included)
    matrix: tuple           # (indptr, cols, vals): the local CSR rows, global columns
    rhs: np.ndarray         # per row (Pa/m^2 times the row scaling)
    guess: np.ndarray       # per row: last step's pressure (Pa) on the solved rows
    solved: np.ndarray      # per row: not an identity row
    p_surface: np.ndarray   # owned: the Dirichlet pressures the effects set (Pa)


class DivergenceError(RuntimeError):
    """The run produced an unphysical state; the message says what, where and when."""


def min_shift_pressure_gradient(state, grad):
    """<grad P>_i = d/n0 sum_j (P_j - P_i,min) r_ij/|r_ij|^2 w_ij over fluid and
    wall neighbours within re_pnd (Koshizuka & Oka 1996; Pa/m), every owned
    fluid row (the rows the correction moves; the others are left as they are):
    the default when no effect set a surface pressure."""
    ctx = state.ctx
    gradient_scalar_rows(state.fluid_rows, state.pos, state.kind, state.ptr_pnd, state.idx_pnd,
                         state.pressure, ctx.re_pnd, state.dim / ctx.n0, MASK_FLUID_WALL, True, grad)


class KeptList(NamedTuple):
    """A neighbour list kept over steps (``[kernel] keep_skin``): the halo plan of its build,
    the list (ptr, idx) within r_list + keep_skin then, and the owned positions then (m)."""
    plan: HaloPlan
    lists: tuple
    pos: np.ndarray


class Simulation:
    """A scene's particles on this rank, stepped in time."""

    def __init__(self, scene, comm=None, petsc_args=()):
        self.scene = scene
        self.comm = comm or MPI.COMM_WORLD
        self.rank = self.comm.Get_rank()
        self.size = self.comm.Get_size()
        self.ctx = Context.from_scene(scene)
        self.effects = build_effects(scene, self.ctx)
        # the main list's radius: every effect's radius but the reach read only between surface
        # particles (the height fit's, Effect.surface_radius), which has its own list (StepState.surface_list)
        skin = self.ctx.skin
        self.r_list = max([self.ctx.re_pnd, self.ctx.re_lap] + [e.radius for e in self.effects]) + skin
        # the halo width and the cell side of the particles' order and of every list's order: the
        # longest reach + skin. The order stays that of one list at this radius (so the sums do not
        # change when the height fit's reach moves to its own list; docs/journal/3d.md, session s22-d3b)
        self.r_halo = max(self.r_list, max([e.surface_radius for e in self.effects], default=0.0) + skin)
        self.r_lap = self.ctx.re_lap + skin   # the Laplacian's sub-list (when shorter than the list)
        self.r_pnd = self.ctx.re_pnd + skin   # the short operators' sub-list
        # [kernel] keep_skin (m; 0: a list every step): the list kept over steps reaches this much
        # further, and so do the halo and the cells of the particles' and the lists' order
        self.keep_skin = scene.kernel.keep_skin * scene.l0
        # (the halo's width r_halo + keep_skin; the cells stay r_halo's where that is long enough
        # for the kept list, so right after a build its order is the order without keep_skin)
        self.r_order = max(self.r_halo, self.r_list + self.keep_skin)
        self.r_halo_kept = self.r_halo + self.keep_skin
        self._kept = None                # with keep_skin: the kept list (KeptList), None: build at the next step
        self._kept_fill = None           # entries per owned particle of the last kept list (its buffer size)
        self.list_builds = 0             # steps that built their neighbour list (all of them without keep_skin)
        self._cells = None               # this step's cell_order of the sorted particles, when it was taken
        pos, vel, kind, normal = build_particles(scene)
        gid = np.arange(len(pos), dtype=np.int64)
        self.moving_walls = MovingWalls.from_scene(scene, pos, kind, gid)   # [[gate]] blocks, or None
        self.n_total = len(pos)
        self.n_fluid_total = int((kind == FLUID).sum())
        self.x_range = (scene.domain_lo[0], scene.domain_hi[0])
        share = gid % self.size == self.rank
        self.reducer = Reducer(self.comm)
        # slabs or boxes ([parallel] decomposition), balanced on every rank's share of the particles
        self.decomposition = build_decomposition(scene, self.comm, self.reducer)
        self.decomposition.rebalance(pos[share], kind[share])
        mine = self.decomposition.owner(pos) == self.rank
        self.parts = Particles(pos[mine].copy(), vel[mine].copy(), np.zeros(int(mine.sum())), kind[mine].copy(),
                               gid[mine], normal[mine].copy())
        self.ppe = PressureSolver(self.comm, scene.pressure.petsc_options, scene.pressure.rtol,
                                  scene.pressure.max_it, scene.pressure.preconditioner_reuse_steps, scene.dim,
                                  expected_rows=int((kind != DUMMY).sum()))
        self._list_fill = None           # neighbour-list entries per owned particle, last step (buffer size)
        self._unsorted = 0               # steps since the particles were put in cell order (reuse only)
        self.t = 0.0
        self.step_no = 0
        self.stage = StageTimer()        # ``with self.stage(name):`` times a stage (time_<name>)
        self.ppe_source = ppe_source(scene.pressure)      # the PPE's source term (mpsmpi/ppe_source.py)
        self.needs_surface_n = (self.ppe_source.needs_pnd_n
                                or any(getattr(e, "needs_surface", False) for e in self.effects))
        # an effect that sets surface pressures may say how their gradient is taken
        hooks = [h for h in (getattr(e, "pressure_gradient", None) for e in self.effects) if h is not None]
        self.surface_pressure_gradient = hooks[0] if hooks else None
        # effects that add particles to the PPE's free-surface set (the contact line's, [wetting] line_particle)
        self.surface_extensions = [h for h in (getattr(e, "extend_surface", None) for e in self.effects)
                                   if h is not None]
        self.surface_test = surface_test(scene.surface, self.ctx.n0, self.ctx.count0)   # [surface]
        self.pressure_model = pressure_model(self)   # [pressure] model: solve(st) and correct(st)
        self.diag: dict[str, float] = {}
        self.lo = np.asarray(scene.domain_lo)
        self.hi = np.asarray(scene.domain_hi)

    def restart_point(self):
        """The state was just checkpointed: the next step re-sorts the particles
        and sets the preconditioner up afresh, as a run resumed from this
        checkpoint does, so that with preconditioner reuse the resumed run stays
        bit-identical to this one (without reuse every step does both anyway)."""
        if self.scene.pressure.preconditioner_reuse_steps:
            self._unsorted = self.scene.pressure.preconditioner_reuse_steps
        self._kept = None                # a resumed run builds its list at its first step: so does this one

    def stage_names(self):
        """Every stage whose wall time the diagnostics carry (``time_<stage>``)."""
        return (["migrate", "halo", "neighbour", "surface_detection"] + [f"effect_{e.name}" for e in self.effects]
                + ["ppe_assembly", "ppe_solve", "pressure_gradient", "diagnostics", "output"])

    @property
    def timers(self) -> dict[str, float]:
        """Wall time (s) of each stage in the last step."""
        return self.stage.wall

    @property
    def cpu_timers(self) -> dict[str, float]:
        """This thread's CPU time (s) of each stage in the last step."""
        return self.stage.cpu

    def time_step(self):
        """dt from the Courant limit and each active effect's limit (s)."""
        sc = self.scene
        vmax = math.sqrt(max_fluid_speed2(self.parts.vel, self.parts.kind))
        vmax = self.reducer.max(vmax)
        dt = sc.time.dt_max
        if vmax > 0:
            dt = min(dt, sc.time.courant * sc.l0 / vmax)
        for e in self.effects:
            dt = min(dt, e.dt_limit(self))
        if self.moving_walls is not None:
            dt = min(dt, self.moving_walls.dt_limit(self.t, sc.time.dt_max))
        remaining = sc.time.t_end - self.t
        if 0.0 < remaining < END_STEPS * dt:
            # land on t_end in equal steps over the last END_STEPS instead of one
            # or two shortened ones: with the PND source a step of half the size
            # doubles the velocity kick of the same density error (measured: the
            # last frame of a settled sessile drop had 11-75x its kinetic energy)
            dt = remaining / math.ceil(remaining / dt * (1.0 - 1e-9))
        return dt

    # ------------------------------------------------------------------ step
    def step(self):
        """Advance by one time step (collective); returns dt (s)."""
        self.stage.reset(self.stage_names())
        with self.stage("neighbour"):
            build = self._list_due()
        if build:
            with self.stage("migrate"):
                self._migrate()
            with self.stage("neighbour"):
                self._cell_order()
        dt = self.time_step()
        with self.stage("halo"):
            st = self._step_state(dt, build)
        with self.stage("neighbour"):
            self._neighbour_list(st, build)
        if self.needs_surface_n:
            with self.stage("surface_detection"):
                self._surface_at_start(st)

        ke_n = self._kinetic_energy(st)
        self._explicit_stage(st)
        ke_explicit = self._kinetic_energy(st)

        with self.stage("surface_detection"):
            self._surface_at_predictor(st)
        its, res = self.pressure_model.solve(st)
        with self.stage("pressure_gradient"):
            self.pressure_model.correct(st)
        ke_pressure = self._kinetic_energy(st)

        for e in self.effects:
            with self.stage(f"effect_{e.name}"):
                e.correct(st)
        # where the step's kinetic energy came from (summed over the ranks in _diagnostics)
        st.diag_sum["work_explicit"] = ke_explicit - ke_n
        st.diag_sum["work_pressure"] = ke_pressure - ke_explicit
        st.diag_sum["work_corrections"] = self._kinetic_energy(st) - ke_pressure

        self._keep_owned(st)
        with self.stage("diagnostics"):
            self._diagnostics(st, its, res)
        return dt

    # ------------------------------------------------------------------ stages
    def _migrate(self):
        """Every owned particle to the rank whose slab or box holds it (rebalanced every
        ``parallel.rebalance_every`` steps)."""
        sc = self.scene
        if sc.parallel.rebalance_every and self.step_no % sc.parallel.rebalance_every == 0 and self.step_no:
            self.decomposition.rebalance(self.parts.pos, self.parts.kind)
        self.parts = migrate(self.comm, self.parts, self.decomposition)

    def _cell_order(self):
        """Owned particles in (cell, gid) order on the neighbour list's grid.

        A particle's neighbours are near it in memory (the kernels' gathers stay
        in cache at 1e6 particles) and its PPE row is nearly sorted already.
        The order is a function of the positions and ids only, so a resumed
        run takes the same order as an uninterrupted one. With preconditioner
        reuse the order is kept until the next set-up: a kept AMG hierarchy is
        tied to its rows, and a re-sort shifts every row behind a particle
        that changed cell (reuse then cost 41 CG iterations a step instead
        of 5.6 on the 1e5 dam break, docs/journal/performance.md session 9).
        """
        reuse = self.scene.pressure.preconditioner_reuse_steps
        self._cells = None
        if not reuse or self.ppe.sets_up_next() or self._unsorted >= reuse:
            keys, ncell, order = cell_order(self.parts.pos, self.parts.gid, self.r_order)
            self.parts = self.parts.take(order)
            # the neighbour search bins the same positions on the same grid (without halo: the same box)
            self._cells = (keys[order], ncell, None)
            self._unsorted = 0
            self.ppe.rows_moved()        # the next solve sets up
        else:
            self._unsorted += 1

    def _list_due(self):
        """Whether this step builds its neighbour list (collective with ``keep_skin``): always
        without ``keep_skin``; with it, when there is no kept list, at a rebalancing step, or
        when a particle has moved more than keep_skin / 2 since the build (then no pair that
        was beyond r_list + keep_skin at the build can have come within r_list, the reach
        of the step's list). Between builds the particles keep their rank, order and halo
        plan (its width r_halo + keep_skin), so the kept list's indices stay theirs."""
        if not self.keep_skin:
            return True
        every = self.scene.parallel.rebalance_every
        due = (self._kept is None or len(self._kept.pos) != self.parts.n
               or bool(every and self.step_no % every == 0 and self.step_no))
        moved = math.inf if due else math.sqrt(max_displacement2(self.parts.pos, self._kept.pos))
        return self.reducer.max(moved) > 0.5 * self.keep_skin

    def _step_state(self, dt, build=True):
        """The step's local arrays: the owned particles and their halo copies within the list
        radius (between builds of a kept list, the copies its halo plan names)."""
        plan = HaloPlan(self.comm, self.decomposition, self.parts.pos, self.r_halo_kept) if build else self._kept.plan
        halo = plan.gather(self.parts)
        return StepState(self.parts, halo, plan, dt, self.ctx, self.reducer)

    def _neighbour_list(self, st, build=True):
        """One neighbour list at r^n (the largest radius + skin), its re_pnd + skin
        sub-list and, when the list reaches further (a longer-range effect), its
        re_lap + skin sub-list (the Laplacian's operators then scan 0.6 of the
        entries on the CSF drop), all in the (cell, gid) order of cells of side
        ``r_halo``. When an effect reads further between surface particles only
        (``surface_radius``), the positions are kept for its own list
        (``StepState.surface_list``). With ``keep_skin`` the step's lists are taken from
        the kept list (at r_list + keep_skin, built when ``_list_due``) at r^n: the same
        entries as a search, in the kept list's order (``filtered_list``)."""
        radii = (self.r_pnd,) + ((self.r_lap,) if self.r_lap < self.r_list else ())
        cells = self._cells if len(st.pos) == st.n_own else None
        self._cells = None               # one step's sort, used once
        n = st.n_own
        if not self.keep_skin:
            lists = build_neighbour_list(st.pos, st.gid, n, self.r_list, radii, self._list_fill, cells,
                                         order_cell=self.r_order)
            self.list_builds += 1
        else:
            if build:
                kept = build_neighbour_list(st.pos, st.gid, n, self.r_list + self.keep_skin, None, self._kept_fill,
                                            cells, order_cell=self.r_order)
                self._kept = KeptList(st.plan, kept, st.pos[:n].copy())
                self._kept_fill = (len(kept[1]) / max(n, 1),)
                self.list_builds += 1
            ptr, idx = self._kept.lists
            lists = filtered_list(ptr, idx, st.pos, n, self.r_list, radii, self._list_fill)
        self._list_fill = tuple(len(i) / max(n, 1) for i in lists[1::2])
        st.ptr, st.idx, st.ptr_pnd, st.idx_pnd = lists[:4]
        if len(lists) > 4:
            st.ptr_lap, st.idx_lap = lists[4:]
        st.order_cell = self.r_order
        st.reach = self.r_halo
        if self.r_order > self.r_list:
            st.pos_n = st.pos.copy()     # the explicit stage moves st.pos in place

    def _surface_at_start(self, st):
        """PND and free-surface flags at r^n (for the mixed source and the explicit terms that read them)."""
        st.pnd_n = np.zeros(st.n_own)
        number_density(st.pos, st.kind, st.ptr_pnd, st.idx_pnd, self.ctx.re_pnd, MASK_ALL, st.pnd_n)
        st.surface_n = st.halo_values(self._surface_flags(st, st.pnd_n))

    def _explicit_stage(self, st):
        """u* = u + dt sum_e a_e(r^n), r* = r + dt u* on the fluid rows."""
        n, dt = st.n_own, st.dt
        acc = np.zeros((n, st.dim))
        for e in self.effects:
            with self.stage(f"effect_{e.name}"):
                e.accelerate(st, acc)
        explicit_update(st.vel, st.pos, acc, dt, st.fluid_owned)
        if self.moving_walls is not None:
            # the gates where their laws have them at t + dt, for the predictor's PND and the PPE
            self.moving_walls.move(st.pos[:n], st.vel[:n], st.gid[:n], self.t + dt)
        with self.stage("halo"):
            st.refresh_halo(pos=True, vel=True)

    def _surface_at_predictor(self, st):
        """PND n* and the free-surface flags at r* (the PPE's)."""
        st.pnd = np.zeros(st.n_own)
        number_density(st.pos, st.kind, st.ptr_pnd, st.idx_pnd, self.ctx.re_pnd, MASK_ALL, st.pnd)
        st.surface = self._surface_flags(st, st.pnd)
        for extend in self.surface_extensions:
            st.surface = extend(st, st.surface)

    def _pressure_stage(self, st):
        """P^{n+1} on the owned rows and their halo copies; returns (CG iterations, residual)."""
        pressure, its, res = self._solve_pressure(st, st.pnd, st.surface)
        st.pressure[:st.n_own] = pressure
        with self.stage("halo"):
            st.refresh_halo(pressure=True)
        return its, res

    def _pressure_correction(self, st):
        """u^{n+1} = u* - dt/rho <grad P>,  r^{n+1} = r* + dt (u^{n+1} - u*) on the fluid rows.

        Where an effect set surface pressures (on any rank: the choice guards
        halo messages, so every rank takes the same one), that effect's
        ``pressure_gradient`` takes the gradient; otherwise the min-shift
        gradient of every row.
        """
        n = st.n_own
        grad = np.zeros((n, st.dim))
        if st.surface_pressure_set and self.surface_pressure_gradient is not None:
            self.surface_pressure_gradient(st, st.surface, grad)
        else:
            min_shift_pressure_gradient(st, grad)
        pressure_update(st.vel, st.pos, grad, -st.dt / self.ctx.rho, st.dt, st.fluid_owned)

    def _keep_owned(self, st):
        """The owned rows become the particles of this rank; the clock advances."""
        n = st.n_own
        self.parts = Particles(st.pos[:n].copy(), st.vel[:n].copy(), st.pressure[:n].copy(),
                               st.kind[:n].copy(), st.gid[:n].copy(), st.normal[:n].copy(), st.surface.copy(),
                               None if st.layer is None else st.layer.copy())
        self.t += st.dt
        self.step_no += 1

    def _kinetic_energy(self, st):
        """sum (m/2) |u|^2 over this rank's fluid particles (J; J/m in 2D), m = rho l0^d."""
        u = st.vel.take(st.fluid_rows, axis=0)
        return 0.5 * self.ctx.rho * self.scene.l0 ** st.dim * float(np.einsum("ij,ij->", u, u))

    def _surface_flags(self, st, pnd):
        """Free-surface flags of the owned particles whose PND is ``pnd`` (the scene's
        ``surface_test``; with a hysteresis its memory is the last step's PPE flags)."""
        ctx = self.ctx
        return self.surface_test.flags(pnd, (st.pos, st.kind, st.ptr_pnd, st.idx_pnd, ctx.re_pnd), st.was_surface)

    def _rows(self, st, surface):
        """(in_system, row_all, rows, sys_all): ``in_system`` the owned particles
        whose pressure is solved for (fluid and wall particles off the free
        surface), ``rows`` the owned particles that have a PPE row, ``row_all``
        every local particle's global row (-1 if none) and ``sys_all`` the local
        particles in the system (collective: an exclusive scan and a halo refresh).

        Normally ``rows`` is ``in_system``. With preconditioner reuse every fluid
        and wall particle keeps a row (an identity row P = 0 while it is off the
        system), so that a kept AMG hierarchy still matches the rows when a
        particle enters or leaves the free surface: a changed row count renewed
        the solver, and the same count over a changed set shifted every row
        behind the change (157-214 CG iterations in such steps of the 1e5 CSF
        drop on 2 ranks, docs/journal/performance.md session 9)."""
        n = st.n_own
        keep_all = bool(self.scene.pressure.preconditioner_reuse_steps)
        in_system, rows, n_rows = system_rows(st.kind[:n], surface, keep_all)
        row_of = number_rows(rows, self.reducer.offset(int(n_rows)))
        if st.plan.size == 1:      # no halo: these are every local particle's rows (and no message)
            return in_system, row_of, rows, in_system
        if not keep_all:
            row_all = st.halo_values(row_of.astype(np.float64)).astype(np.int64)
            return in_system, row_all, rows, row_all >= 0
        both = st.halo_values(np.column_stack([row_of.astype(np.float64), in_system.astype(np.float64)]))
        return in_system, both[:, 0].astype(np.int64), rows, both[:, 1] > 0.5

    def _solve_pressure(self, st, pnd, surface):
        """P^{n+1} on the owned particles (Pa), the CG iterations and the
        relative residual. ``surface`` may gain particles here: rows cut off
        from every Dirichlet particle (pressure_anchoring.py)."""
        with self.stage("ppe_assembly"):
            ppe = self._assemble_pressure(st, pnd, surface)
        with self.stage("ppe_solve"):
            x, its, res = self.ppe.solve(*ppe.matrix, ppe.rhs, ppe.guess, ppe.solved)
        pressure = np.zeros(st.n_own)
        pressure[ppe.rows] = x
        if self.scene.pressure.clip_negative:
            np.maximum(pressure, 0.0, out=pressure)
        off = ~ppe.in_system
        pressure[off] = ppe.p_surface[off]
        return pressure, its, res

    def _assemble_pressure(self, st, pnd, surface):
        """The PPE of this step: its rows, right-hand side, matrix (CSR), the
        surface pressures of the effects, the solved (non-identity) rows and the guess.

        The effects' surface pressures come first: the assembly's pass over the
        Laplacian list then also moves them to the right-hand side (one walk of
        the list instead of two). Rows found detached change the surface, and
        then both are made again."""
        sc, ctx = self.scene, self.ctx
        dt, rho = st.dt, ctx.rho
        p = sc.pressure
        in_system, row_all, rows, sys_all = self._rows(st, surface)
        p_surface, p_dirichlet = self._surface_pressures(st, surface)
        coef = 2 * st.dim / (ctx.lam * ctx.n0_lap)
        diag_extra = p.compressibility * rho / dt ** 2
        indptr, cols, vals, dirichlet = self._assemble_matrix(st, row_all, sys_all, coef, diag_extra, p_dirichlet)
        if diag_extra == 0.0:
            # a block of rows with no Dirichlet path is singular (the AMG set-up
            # fails on it): such a detached body is free surface, as any other
            # (an identity row is anchored: it is never detached)
            detached = unanchored_rows(st, rows, row_all, indptr, cols, vals)
            n_detached = int(detached.sum())
            st.diag_sum["ppe_detached"] = float(n_detached)
            if self.reducer.any(n_detached > 0):
                surface |= detached
                in_system, row_all, rows, sys_all = self._rows(st, surface)
                p_surface, p_dirichlet = self._surface_pressures(st, surface)
                indptr, cols, vals, dirichlet = self._assemble_matrix(st, row_all, sys_all, coef, diag_extra,
                                                                      p_dirichlet)
        src = self.ppe_source(st, pnd, ctx)
        rhs, guess, solved = rhs_and_guess(rows, in_system, src, st.pressure[:st.n_own],
                                           np.empty(0) if dirichlet is None else dirichlet)
        return PressureSystem(in_system, rows, (indptr, cols, vals), rhs, guess, solved, p_surface)

    def _surface_pressures(self, st, surface):
        """(p_surface, p_dirichlet): the pressures the effects set on the owned
        free-surface particles (Pa; a Laplace jump), and the same over every
        local particle when any rank set one (else None)."""
        p_surface = np.zeros(st.n_own)
        for e in self.effects:
            e.surface_pressure(st, surface, p_surface)
        # a decision of all ranks: it guards halo messages (here and in the
        # pressure gradient), which a rank without surface fluid would skip
        st.surface_pressure_set = self.reducer.any(p_surface.any())
        return p_surface, (st.halo_values(p_surface) if st.surface_pressure_set else None)

    def _assemble_matrix(self, st, row_all, sys_all, coef, diag_extra, p_dirichlet):
        """(indptr, cols, vals, dirichlet) of this rank's rows: the CSR matrix and,
        with surface pressures ``p_dirichlet``, their term of the right-hand side
        per row (coef sum_j w_ij P_j over the Dirichlet neighbours; else None)."""
        from petsc4py import PETSc

        ptr_lap, idx_lap = st.laplacian_list()
        n_rows = int((row_all[:st.n_own] >= 0).sum())
        dirichlet = np.zeros(n_rows) if p_dirichlet is not None else None
        indptr, cols, vals = assemble_csr(st.pos, st.kind, row_all, ptr_lap, idx_lap, self.ctx.re_lap, coef,
                                          diag_extra, PETSc.IntType, sys_all, p_dirichlet, dirichlet)
        return indptr, cols, vals, dirichlet

    def _diagnostics(self, st, its, res):
        """The step's diagnostics (``self.diag``), summed or maximised over the ranks; raises
        ``DivergenceError`` on a NaN or a particle outside the domain."""
        pnd, surface = st.pnd, st.surface
        n = st.n_own
        d = st.dim
        m = self.ctx.rho * self.scene.l0 ** d
        own = (st.pos[:n], st.vel[:n], st.kind[:n], surface, pnd, self.lo.astype(float), self.hi.astype(float))
        sums = np.zeros(7 + 2 * d + len(st.diag_sum))
        big = np.empty(2 * d + 1)
        step_statistics(*own, sums[:7 + 2 * d], big)
        sums[0] *= 0.5 * m
        sums[7 + 2 * d:] = list(st.diag_sum.values())
        if sums[1] > 0:
            big[2 * d] = np.sqrt(big[2 * d])
        self.reducer.sum_into(sums)
        self.reducer.max_into(big)
        axes = "xyz"[:d]
        diag = {"dt": st.dt, "ppe_iterations": float(its), "ppe_residual": res,
                "kinetic_energy": sums[0], "n_fluid": sums[1], "n_surface": sums[2],
                "pnd_interior_mean": sums[3] / max(sums[4], 1) / self.ctx.n0, "max_speed": big[2 * d]}
        nf = max(sums[1], 1.0)
        for a in range(d):
            diag[f"{axes[a]}_max"] = big[a]
            diag[f"{axes[a]}_min"] = -big[d + a]
            c = sums[7 + a] / nf
            diag[f"centroid_{axes[a]}"] = c
            diag[f"inertia_{axes[a]}{axes[a]}"] = sums[7 + d + a] / nf - c * c
        # mode-2 deformation of a drop: (Ixx - Iyy)/(Ixx + Iyy) of the fluid's central second moments
        ixx, iyy = diag["inertia_xx"], diag["inertia_yy"]
        diag["deformation"] = (ixx - iyy) / (ixx + iyy) if ixx + iyy > 0 else 0.0
        for k, v in zip(st.diag_sum, sums[7 + 2 * d:]):
            diag[k] = v
        self.diag = diag
        if sums[5] > 0 or sums[6] > 0:
            self._raise_divergence(st, int(sums[5]), int(sums[6]))

    def _raise_divergence(self, st, n_bad, n_out):
        n = st.n_own
        bad = ~np.isfinite(st.pos[:n]).all(axis=1) | ~np.isfinite(st.vel[:n]).all(axis=1)
        outside = np.any((st.pos[:n] < self.lo) | (st.pos[:n] > self.hi), axis=1)
        sel = np.nonzero(bad | outside)[0][:3]
        local = [f"id {int(st.gid[i])} at {np.round(st.pos[i], 6).tolist()}" for i in sel]
        allw = self.reducer.gather(local)
        where = "; ".join(s for r in allw for s in r)[:400]
        what = []
        if n_bad:
            what.append(f"{n_bad} particles with NaN/inf position or velocity")
        if n_out:
            what.append(f"{n_out} particles outside the domain")
        raise DivergenceError(f"step {self.step_no} (t = {self.t:.6g} s): {' and '.join(what)}: {where}")

    def gather_owned(self):
        return self.parts
