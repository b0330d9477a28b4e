"""The exact linear normal mode of a free 2D viscous liquid cylinder (no outer fluid).

Lamb's results (``analysis.oscillation``) are the low-viscosity limit: the
inviscid frequency omega0^2 = sigma n(n^2-1)/(rho R^3) and the damping
gamma = 2n(n-1) nu/R^2 of the irrotational flow. At finite viscosity the
free surface carries a vortical layer of depth ~ (nu/omega)^(1/2), and both
the damping and the frequency have corrections of relative order
(nu/(omega R^2))^(1/2) (for plane waves the same order, Lamb 1932, ch. XI).
This module solves the linearised Navier-Stokes problem for the mode
r = R + zeta e^(st) cos(n theta) exactly:

    u = grad phi + curl(psi z),  phi = A r^n cos(n theta),  psi = B I_n(q r) sin(n theta),
    q^2 = s/nu,  p = -rho s phi,

with, at r = R, the kinematic condition s zeta = u_r, no tangential stress
r d/dr(u_theta/r) + (1/r) du_r/dtheta = 0, and the normal stress
rho s phi + 2 mu du_r/dr + sigma (n^2-1) zeta/R^2 = 0 (the linearised
Laplace jump). Its determinant in (A, B, zeta) vanishes at the mode's
s = -gamma + i omega (1/s), found by a secant iteration from Lamb's values.
(The derivation is this module's own; as nu -> 0 it returns Lamb's values,
tests/test_viscosity_central.py.)
"""
from __future__ import annotations

import cmath
import math

import numpy as np


def bessel_i(n, x, terms=400):
    """I_n(x) for complex x by its power series sum_k (x/2)^(2k+n)/(k!(k+n)!) (|x| up to ~30 here)."""
    term = (x / 2) ** n / math.factorial(n)
    total = term
    for k in range(1, terms):
        term *= (x / 2) ** 2 / (k * (k + n))
        total += term
        if abs(term) < 1e-18 * abs(total):
            break
    return total


def _determinant(s, n, R, nu, rho, sigma):
    mu = rho * nu
    q = cmath.sqrt(s / nu)
    x = q * R
    i_n = bessel_i(n, x)
    di = (bessel_i(n - 1, x) + bessel_i(n + 1, x)) / 2          # I_n'
    ddi = i_n * (1 + n * n / x ** 2) - di / x                    # I_n'' from Bessel's equation
    # u_r = U_r cos, U_r = A n r^(n-1) + B n I_n(qr)/r; u_theta = -(A n r^(n-1) + B q I_n'(qr)) sin
    ur = (n * R ** (n - 1), n * i_n / R)
    dur = (n * (n - 1) * R ** (n - 2), n * (q * di / R - i_n / R ** 2))
    shear = (-n * (n - 2) * R ** (n - 2) - n * n * R ** (n - 2), -q * (q * ddi - di / R) - n * n * i_n / R ** 2)
    m = np.array([[-ur[0], -ur[1], s],
                  [shear[0], shear[1], 0.0],
                  [rho * s * R ** n + 2 * mu * dur[0], 2 * mu * dur[1], sigma * (n * n - 1) / R ** 2]],
                 dtype=complex)
    return np.linalg.det(m)


def viscous_cylinder_mode(sigma, rho, radius, nu, mode=2, tol=1e-13, max_it=200):
    """(damping gamma (1/s), period 2 pi/omega (s)) of the exact linear mode ``mode`` of a free 2D
    liquid cylinder of radius ``radius`` (m), surface tension ``sigma`` (N/m), density ``rho``
    (kg/m^3), kinematic viscosity ``nu`` (m^2/s)."""
    n = mode
    w0 = math.sqrt(sigma * n * (n * n - 1) / (rho * radius ** 3))
    z0 = complex(-2 * n * (n - 1) * nu / radius ** 2, w0)
    scale = _determinant(z0, n, radius, nu, rho, sigma)

    def f(s):
        return _determinant(s, n, radius, nu, rho, sigma) / scale

    z = secant_root(f, z0, tol, max_it, "viscous_cylinder_mode")
    return -z.real, 2 * math.pi / z.imag


def secant_root(f, z0, tol, max_it, name):
    """A root of the complex function ``f`` by the secant method from z0 and z0 (1 + 1e-3), converged
    when a step moves it by less than ``tol`` of its size; RuntimeError (naming ``name``) after
    ``max_it`` steps. The mode equations' determinants are analytic in s, so the secant converges
    superlinearly from Lamb's inviscid root."""
    z1 = z0 * (1 + 1e-3)
    f0, f1 = f(z0), f(z1)
    for _ in range(max_it):
        z2 = z1 - f1 * (z1 - z0) / (f1 - f0)
        if abs(z2 - z1) < tol * abs(z2):
            return z2
        z0, f0, z1, f1 = z1, f1, z2, f(z2)
    raise RuntimeError(f"{name}: no root after {max_it} secant steps")
