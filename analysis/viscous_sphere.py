"""The exact linear normal mode of a free viscous liquid sphere (no outer fluid).

Lamb's 3D results (``analysis.oscillation``) are the low-viscosity limit: the
inviscid frequency omega0^2 = sigma l(l-1)(l+2)/(rho R^3) and the damping
gamma = (l-1)(2l+1) nu/R^2 of the irrotational flow. At finite viscosity a
vortical layer of depth ~ (nu/omega)^(1/2) under the free surface corrects
both at relative order (nu/(omega R^2))^(1/2). This module solves the
linearised Navier-Stokes problem for the mode r = R + zeta e^(st) Y_l (the
problem of Reid 1960 and Chandrasekhar 1961, ch. XII, derived here again in
the variables of ``analysis.viscous_cylinder``):

    u = grad phi + curl curl (r psi),   phi = A r^l Y_l,   psi = B i_l(q r) Y_l,
    q^2 = s/nu,   p = -rho s phi,

i_l the modified spherical Bessel function of the first kind (the poloidal
field solves s u = nu lap u with no pressure). With u_r = U_r(r) Y_l and the
tangential velocity U_t(r) r grad Y_l:

    potential:  U_r = A l r^(l-1),              U_t = A r^(l-1),
    vortical:   U_r = B l(l+1) i_l(q r)/r,      U_t = B (i_l(q r)/r + q i_l'(q r)),

and at r = R the kinematic condition s zeta = U_r, no tangential stress
U_t' - U_t/r + U_r/r = 0, and the normal stress (the linearised Laplace jump,
the mean curvature 2/R + (l-1)(l+2) zeta Y_l/R^2)

    rho s A R^l + 2 mu U_r' + sigma (l-1)(l+2) zeta / R^2 = 0.

The determinant of these three rows in (A, B, zeta) vanishes at the mode's
s = -gamma + i omega (1/s), found by a secant iteration from Lamb's values.
The vortical column is divided by i_l(qR), which leaves the root unchanged
and needs only the ratio i_(l+1)/i_l (a continued fraction, stable for every
complex argument, where the power series of i_l loses its digits at the
large |qR| of small viscosity). As nu -> 0 it returns Lamb's values
(tests/test_viscous_sphere.py).
"""
from __future__ import annotations

import math

import numpy as np

from .viscous_cylinder import secant_root


def bessel_ratio(l, x, depth=None):
    """i_(l+1)(x) / i_l(x) for complex x (the modified spherical Bessel functions), by the
    continued fraction 1 / ((2l+3)/x + 1 / ((2l+5)/x + ...)) evaluated from ``depth`` terms down
    (default 2|x| + 60: the fraction's terms are then far past |x|, where it has converged)."""
    if depth is None:
        depth = int(2 * abs(x)) + 60
    t = 0.0
    for k in range(depth, -1, -1):
        t = 1.0 / ((2 * l + 3 + 2 * k) / x + t)
    return t


def _determinant(s, l, R, nu, rho, sigma):
    mu = rho * nu
    q = np.sqrt(complex(s) / nu)
    x = q * R
    # i_l, i_l', i_l'' over i_l(x): i_l' = i_(l+1) + (l/x) i_l; i_l'' from the modified spherical
    # Bessel equation x^2 y'' + 2 x y' - (x^2 + l(l+1)) y = 0
    d1 = bessel_ratio(l, x) + l / x
    d2 = 1 + l * (l + 1) / x ** 2 - 2 * d1 / x
    L = l * (l + 1)
    ur = (l * R ** (l - 1), L / R)
    dur = (l * (l - 1) * R ** (l - 2), L * (q * d1 / R - 1 / R ** 2))
    # U_t' - U_t/r + U_r/r: potential 2(l-1) r^(l-2); vortical q^2 i_l'' + (l(l+1) - 2) i_l / r^2
    shear = (2 * (l - 1) * R ** (l - 2), q * q * d2 + (L - 2) / R ** 2)
    m = np.array([[-ur[0], -ur[1], s],
                  [shear[0], shear[1], 0.0],
                  [rho * s * R ** l + 2 * mu * dur[0], 2 * mu * dur[1], sigma * (l - 1) * (l + 2) / R ** 2]],
                 dtype=complex)
    return np.linalg.det(m)


def viscous_sphere_mode(sigma, rho, radius, nu, mode=2, start=None, tol=1e-13, max_it=200):
    """(damping gamma (1/s), period 2 pi/omega (s)) of the exact linear mode ``mode`` (l >= 2) of a
    free liquid sphere of radius ``radius`` (m), surface tension ``sigma`` (N/m), density ``rho``
    (kg/m^3), kinematic viscosity ``nu`` (m^2/s). The secant starts from ``start`` (s, complex 1/s;
    default Lamb's -gamma + i omega0, the oscillating mode); a root on the real axis (an aperiodic
    mode) has the period inf."""
    l = mode
    w0 = math.sqrt(sigma * l * (l - 1) * (l + 2) / (rho * radius ** 3))
    z0 = complex(-(l - 1) * (2 * l + 1) * nu / radius ** 2, w0) if start is None else complex(start)
    scale = _determinant(z0, l, radius, nu, rho, sigma)

    def f(s):
        return _determinant(s, l, radius, nu, rho, sigma) / scale

    z = secant_root(f, z0, tol, max_it, "viscous_sphere_mode")
    return -z.real, 2 * math.pi / abs(z.imag) if abs(z.imag) > tol * abs(z) else math.inf

