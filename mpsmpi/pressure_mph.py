"""The MPH pressure: compression only, with an implicit bulk viscosity (``[pressure] model = "mph"``).

After Kondo's Moving Particle Hydrodynamics, implicit form (MPH-I: Kondo,
Comput. Part. Mech. 8 (2021) 69-86; with the attraction of Kondo & Matsumoto,
CMAME 385 (2021) 114072). The paper's text was not available here; the
structure below was checked against the authors' GPLv3 program
(Masahiro-Kondo-AIST/MphImplicit, read, not copied: the pressure
P = kappa max(0, n - n0) - lambda div u on every particle, the pair force
(P_i + P_j) w_p' e_ij, the kernel (1 - r/h)^2 with h = 1.75 l0, an SPD
system solved by CG). The normalisation, the implicit elastic term and the
scalar (pressure) form of the system are ours (assumptions A1-A3 below).

Pressure of every fluid and wall particle (Pa), no free-surface condition:

    P_i = kappa psi_i^+ + lambda dpsi_i/dt,   psi^+ = max(0, psi)               (1)

psi_i = (n_i - n0_p)/N_p the compression read from the pressure number density
(``kernels.mph`` eq. (1)), dpsi/dt = (B u)_i its rate (``kernels.mph`` eq. (2)).
kappa (Pa) is the bulk modulus, active only where the particle is compressed
(psi > 0: a free surface or a stretched liquid pulls nothing); lambda (Pa s)
is the bulk viscosity, on every particle.

It is the pressure of an energy and a dissipation: with
E = V sum_i (kappa/2) (psi_i^+)^2 and R = V sum_i (lambda/2) (dpsi_i/dt)^2
(V = l0^d), F_i = -dE/dx_i - dR/du_i = -V (B^T P)_i
= (V/N_p) sum_j (P_i + P_j) |w_p'(r_ij)| (-e_ij): repulsive, antisymmetric pair
by pair (momentum conserved), and the pressure's work is -V sum P dpsi/dt, so
that the bulk viscosity only dissipates. The attraction of
``surface_tension.model = "attraction"`` is an energy of the same kind (its
P_a = a (n_a - 1)/l0 < 0 is dE_a/dn_a per l0^d, ``effects.attraction``); it
acts in the explicit stage, this pressure balances it. In the bulk at rest
P_a = 0 and (1) is the whole pressure, so a drop's core P reads the jump
sigma/R directly.

A1, normalisation (ours): n0_p = sum_lattice w_p, N_p = sum_lattice
(-w_p'(r) r)/d. A uniform dilation by eps changes n by -d N_p eps, so psi is
the lattice's volumetric compression to first order, and the virial pressure
of the pair forces under a uniform P is P exactly (with n0_p in place of N_p,
as a continuum argument would give, the lattice sums differ and the read
pressure would be off by their ratio).

A2, time discretisation (ours: MPH-I treats kappa explicitly, which needs
lambda >~ kappa dt for stability). The stepper's predictor r* = r^n + dt u*
gives psi* and B at r*; u^{n+1} = u* - (dt/rho) B_f^T P (B_f: the fluid
columns of B; walls and dummies keep their velocity). The bulk viscosity
is implicit, lambda B u^{n+1}, and so is the elastic term, linearised about
r* where psi* > 0 (backward Euler: psi^{n+1} = psi* + dt B (u^{n+1} - u*)), so
that kappa does not limit dt. With Lambda_i = lambda + kappa dt [psi*_i > 0]:

    P = Lambda B u^{n+1} + kappa [psi* > 0] (psi* - dt B u*)                     (2)

and, eliminating u^{n+1},

    (Lambda^-1 + (dt/rho) B_f B_f^T) P = (kappa psi*^+ + lambda B u*) / Lambda  (3)

A3, the scalar form (ours; MPH-I solves the equivalent velocity system
(rho/dt + lambda B^T B) u = ...). The matrix of (3) is symmetric positive
definite for lambda > 0 (a positive diagonal plus a Gram matrix) on every
particle, free surface included, with no Dirichlet row. Its stencil reaches
2 h (a particle and its neighbours' neighbours), so it is formed as a Gram
product in PETSc: with C = [sqrt(dt/rho) B_f | diag(Lambda^-1/2)], A = C C^T
(``Mat.matTransposeMult``, parallel), then solved by the run's
``PressureSolver`` (CG + BoomerAMG, the PPE's options and KSP handling).
The correction u^{n+1} - u* = -sqrt(dt/rho) (C^T P)_f uses the same C, so
force and divergence are adjoint to round-off.

The wall (``[pressure] wall``): ``"particles"`` (:class:`MphPressure`) as
above, wall particles in n_i and rows of (3) with a pressure of their own;
``"smooth"`` (:class:`SmoothWallMphPressure`) the wall in the fluid's n_i by
its mean density along the face and no wall rows (``kernels.mph_wall``).

Units: kappa Pa, lambda Pa s, rho kg/m^3, dt s, B 1/m, P Pa.
"""
from __future__ import annotations

import math

import numpy as np

from .effects import Effect
from .kernels import WALL
from .kernels.mph import density_rows, rate_rows
from .kernels.mph_wall import add_own_columns, fluid_list, wall_axes, wall_terms
from .lattice_sums import lattice_offsets

RADIUS = 1.75        # h_p / l0: the MPH pressure kernel's radius (the authors' samples use 1.75)


def pressure_norms(d, h_over_l0=RADIUS):
    """(n0_p, N_p) of the perfect lattice (dimensionless; A1): n0_p = sum w_p(r_j),
    N_p = sum (-w_p'(r_j) r_j)/d = (2/d) sum (1 - s_j) s_j, s = r/h, over j != 0 within h."""
    reach = int(math.ceil(h_over_l0)) + 1
    off = lattice_offsets(d, reach)
    r = np.sqrt((off ** 2).sum(axis=1))
    s = r[(r > 0) & (r < h_over_l0)] / h_over_l0
    return float(((1 - s) ** 2).sum()), float((2.0 / d) * ((1 - s) * s).sum())


class MphPressure:
    """Eq. (3) each step, and the correction of u and r by its pressure (A2)."""

    def __init__(self, sim):
        sc = sim.scene
        for e in sim.effects:
            if type(e).surface_pressure is not Effect.surface_pressure:
                raise ValueError(f"pressure.model = 'mph' has no free-surface rows, but the effect {e.name!r} "
                                 f"sets surface pressures (use surface_tension.model = 'attraction')")
        self.sim = sim
        self.kappa = sc.pressure.bulk_modulus
        self.lam = sc.pressure.bulk_viscosity
        self.h = RADIUS * sc.l0
        self.n0, self.norm = pressure_norms(sc.dim)
        # the system is formed at r* from the lists at r^n: the short list (within re_pnd + skin at r^n)
        # holds every pair that comes within h_p during the step when h_p <= re_pnd (as the collision's),
        # in the same order as the list; the list itself reaches the longest effect's radius + skin
        # (the attraction's 3.5 l0: (4.1 / 2.7)^2 = 2.4x the short list's entries in 2D)
        self.short_list = self.h <= sim.ctx.re_pnd
        self._C = None           # this step's C (PETSc), kept for the correction
        self._fluid_rows = None  # local indices of the owned fluid particles (C's velocity columns, in order)
        self._rows = None        # local indices of the owned pressure particles (C's rows, in order)

    def pressure_rows(self, st):
        """Local indices of the owned particles that carry a pressure: fluid and wall."""
        return np.nonzero(st.fluid_owned | (st.kind[:st.n_own] == WALL))[0]

    def lists(self, st):
        """(ptr, idx) the system is formed from: the short list where it holds every pair within h_p."""
        return (st.ptr_pnd, st.idx_pnd) if self.short_list else (st.ptr, st.idx)

    def density(self, st, rows, col_base, extra_col):
        """(n_i of ``kernels.mph`` eq. (1) on ``rows``: every neighbour by the particle kernel, and each
        row's entry count in B) in one pass (``kernels.mph.density_rows``)."""
        ptr, idx = self.lists(st)
        dens, counts, _ = density_rows(st.pos, ptr, idx, self.h, rows, col_base, extra_col)
        return dens, counts

    def rate_rows(self, st, rows, col_base, extra_col, extra_val, scale, counts, int_type):
        """CSR rows of scale B with their extra columns, and (B u) on ``rows`` (``kernels.mph.rate_rows``)."""
        ptr, idx = self.lists(st)
        return rate_rows(st.pos, st.vel, ptr, idx, self.h, self.norm, scale, rows, col_base, extra_col,
                         extra_val, counts, int_type)

    def elastic(self, psi):
        """Where the elastic term kappa psi acts (bool per row): eq. (1)'s psi > 0."""
        return psi > 0.0

    def _drop(self):
        if self._C is not None:
            self._C.destroy()
        self._C = None

    def solve(self, st):
        """P on the owned fluid and wall particles (and their halo copies); returns (CG iterations, residual)."""
        from petsc4py import PETSc

        sim = self.sim
        n, d, dt, rho = st.n_own, st.dim, st.dt, sim.ctx.rho
        with sim.stage("ppe_assembly"):
            rows = self.pressure_rows(st)
            fluid = st.fluid_rows
            n_cols = d * len(fluid) + len(rows)
            start = sim.reducer.offset(n_cols)
            base = np.full(n, -1.0)
            base[fluid] = start + d * np.arange(len(fluid))
            col_base = np.ascontiguousarray(st.halo_values(base).astype(np.int64))
            extra_col = start + d * len(fluid) + np.arange(len(rows), dtype=np.int64)

            dens, counts = self.density(st, rows, col_base, extra_col)
            psi = (dens - self.n0) / self.norm
            compressed = self.elastic(psi)
            big_lambda = self.lam + self.kappa * dt * compressed
            scale = math.sqrt(dt / rho)
            indptr, cols, vals, rate = self.rate_rows(st, rows, col_base, extra_col, 1.0 / np.sqrt(big_lambda),
                                                      scale, counts, PETSc.IntType)
            rhs = (self.kappa * np.where(compressed, psi, 0.0) + self.lam * rate) / big_lambda
            self._drop()
            C = PETSc.Mat().createAIJ(size=((len(rows), None), (n_cols, None)), csr=(indptr, cols, vals),
                                      comm=sim.comm)
            C.assemble()
            A = C.matTransposeMult(C)
            ai, aj, av = A.getValuesCSR()
            A.destroy()
            self._C, self._fluid_rows, self._rows = C, fluid, rows
            guess = st.pressure[:n][rows]
        with sim.stage("ppe_solve"):
            x, its, res = sim.ppe.solve(ai, aj, av, rhs, guess)
        st.pressure[:n] = 0.0
        st.pressure[rows] = x
        with sim.stage("halo"):
            st.refresh_halo(pressure=True)
        return its, res

    def correct(self, st):
        """u^{n+1} = u* - sqrt(dt/rho) (C^T P)_f, r^{n+1} = r* + dt (u^{n+1} - u*) on the fluid rows."""
        d, dt = st.dim, st.dt
        C = self._C
        p = C.createVecLeft()
        y = C.createVecRight()
        p.array[:] = st.pressure[self._rows]
        C.multTranspose(p, y)
        fluid = self._fluid_rows
        du = -math.sqrt(dt / self.sim.ctx.rho) * y.array[:d * len(fluid)].reshape(len(fluid), d)
        p.destroy()
        y.destroy()
        st.vel[fluid] += du
        st.pos[fluid] += dt * du


class SmoothWallMphPressure(MphPressure):
    """``[pressure] wall = "smooth"``: the wall as a rigid body of mean density, not as particles that
    carry a compression of their own.

    The energy is that of (1) over the fluid particles only, E = V sum_fluid (kappa/2) (psi_i^+)^2:
    a rigid wall stores no compression energy, so its particles carry no pressure (no rows of (3);
    their P is 0). The wall still pushes: it enters each fluid particle's density,

        n_i = sum_{fluid j} w_p(r_ij) + sum_{solid j} W_ij,

    with W_ij the wall particle's share averaged over the tangential position (``kernels.mph_wall``
    eq. (1)-(2)): one wall layer adds omega(delta), its lattice-averaged kernel sum at the distance
    delta, wherever the fluid particle stands along it. So sliding the fluid along a flat wall does
    not change E (the particle wall changes it periodically: 0.0020 sigma l0 per first-layer
    particle at theta0 = 30 deg, 92 % of the wall's whole static barrier; docs/journal/attraction.md
    section 13). B is the rate of this psi: the fluid columns of ``kernels.mph`` (2) over the fluid
    neighbours, plus the wall's grad_i W_ij on each fluid row's own columns, so the force -V B_f^T P
    is still -dE/dx and the bulk viscosity still only dissipates. Equal to the particle wall on
    average: a fluid particle at the lattice distance from a flat wall lattice reads the same psi
    as the registry-averaged particle sum. Needs the list to reach sqrt(h_p^2 + (d - 1) (2 l0)^2)
    (2.66 l0 in 2D, 3.33 l0 in 3D: the spline's support along the wall)."""

    def __init__(self, sim):
        super().__init__(sim)
        l0, d = sim.scene.l0, sim.scene.dim
        self.l0 = l0
        reach = math.sqrt(self.h ** 2 + (d - 1) * (2.0 * l0) ** 2)
        if sim.r_list - sim.ctx.skin < reach * (1.0 - 1e-12):
            raise ValueError(f"pressure.wall = 'smooth' needs a neighbour list of {reach / l0:.2f} l0 "
                             f"(the list reaches {(sim.r_list - sim.ctx.skin) / l0:.2f} l0)")
        self._wall = None       # this step's fluid-only list and the wall's gradient (density -> rate_rows)

    def pressure_rows(self, st):
        """The owned fluid particles: the rigid wall carries no pressure."""
        return np.nonzero(st.fluid_owned)[0]

    def density(self, st, rows, col_base, extra_col):
        axis, sign = wall_axes(st.kind, st.normal)
        ptr, idx = fluid_list(*self.lists(st), st.kind, rows)
        dens, counts, _ = density_rows(st.pos, ptr, idx, self.h, rows, col_base, extra_col)
        wall = np.zeros(len(rows))
        grad = np.zeros((len(rows), st.dim))
        rate = np.zeros(len(rows))
        # the wall's spline reaches past h_p along the face: the whole list
        wall_terms(st.pos, st.vel, st.kind, axis, sign, st.ptr, st.idx, self.h, self.l0, rows, wall, grad, rate)
        self._wall = ptr, idx, grad, rate
        return dens + wall, counts

    def rate_rows(self, st, rows, col_base, extra_col, extra_val, scale, counts, int_type):
        ptr, idx, grad, rate_w = self._wall
        indptr, cols, vals, rate = rate_rows(st.pos, st.vel, ptr, idx, self.h, self.norm, scale, rows, col_base,
                                             extra_col, extra_val, counts, int_type)
        add_own_columns(indptr, cols, vals, col_base, rows, (scale / self.norm) * grad)
        return indptr, cols, vals, rate + rate_w / self.norm


# ``[pressure] wall`` of model = "mph": the class chosen once (mpsmpi.pressure_model)
WALLS = {"particles": MphPressure, "smooth": SmoothWallMphPressure}
