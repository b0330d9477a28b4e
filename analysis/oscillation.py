"""Droplet oscillation: fitting a damped cosine and the theory it is compared with.

Fitted model (SI units, t in s)::

    y(t) = mean + trend * t + A exp(-damping * t) cos(omega * t + phase)

``damping`` is the *amplitude* decay rate in 1/s.  The least-squares fit is a
Levenberg-Marquardt iteration written in numpy; the initial guess comes from
the zero crossings and the FFT peak of the detrended signal followed by a
coarse grid search over (omega, damping) with the linear parameters solved
exactly.

Theory (mode n, radius R, surface tension sigma [N/m], density rho [kg/m^3],
kinematic viscosity nu [m^2/s]):

* Lamb (1932), Hydrodynamics, sec. 275 (3D) and the 2D (cylinder) analogue:
  ``omega0^2 = n (n^2 - 1) sigma / (rho R^3)`` in 2D,
  ``omega0^2 = n (n - 1)(n + 2) sigma / (rho R^3)`` in 3D.
* Viscous amplitude decay: 3D ``(n - 1)(2n + 1) nu / R^2`` (Lamb sec. 355);
  2D ``2 n (n - 1) nu / R^2`` (the formula given in the project issue /
  SPEC.md, 4.0 1/s for a 1 mm water drop).
* Damped oscillator: ``T = 2 pi / sqrt(omega0^2 - damping^2)``.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = [
    "fit_damped_oscillation",
    "lamb_omega_2d",
    "lamb_omega_3d",
    "lamb_period_2d",
    "lamb_period_3d",
    "viscous_damping_2d",
    "viscous_damping_3d",
    "damped_period",
    "extents",
    "aspect_signal",
    "deformation",
    "deformation_series",
    "harmonic_moment",
    "relative_amplitude",
]

MIN_PERIODS = 1.5
# the oscillation must remove at least this fraction of the variance about the trend
MIN_EXPLAINED = 0.5


# --------------------------------------------------------------------------- theory
def lamb_omega_2d(sigma, rho, radius, mode=2):
    """Angular frequency [rad/s] of mode n of a 2D (cylindrical) inviscid drop.

    ``omega^2 = n (n^2 - 1) sigma / (rho R^3)`` (Lamb 1932; SPEC.md).
    """
    n = mode
    return math.sqrt(n * (n * n - 1) * sigma / (rho * radius**3))


def lamb_omega_3d(sigma, rho, radius, mode=2):
    """Angular frequency [rad/s] of mode n of a 3D inviscid drop.

    ``omega^2 = n (n - 1)(n + 2) sigma / (rho R^3)`` (Lamb 1932, sec. 275).
    """
    n = mode
    return math.sqrt(n * (n - 1) * (n + 2) * sigma / (rho * radius**3))


def lamb_period_2d(sigma, rho, radius, mode=2):
    """Period [s] ``2 pi / omega`` of the 2D Lamb mode (water, R = 1 mm, n = 2: 9.51 ms)."""
    return 2.0 * math.pi / lamb_omega_2d(sigma, rho, radius, mode)


def lamb_period_3d(sigma, rho, radius, mode=2):
    """Period [s] ``2 pi / omega`` of the 3D Lamb mode."""
    return 2.0 * math.pi / lamb_omega_3d(sigma, rho, radius, mode)


def viscous_damping_2d(nu, radius, mode=2):
    """Amplitude decay rate [1/s] of a 2D drop mode: ``2 n (n - 1) nu / R^2``.

    This is the formula stated in the project issue (SPEC.md: 4.0 1/s for water,
    R = 1 mm, n = 2); weak-damping limit.
    """
    n = mode
    return 2.0 * n * (n - 1) * nu / radius**2


def viscous_damping_3d(nu, radius, mode=2):
    """Amplitude decay rate [1/s] of a 3D drop mode: ``(n - 1)(2n + 1) nu / R^2`` (Lamb sec. 355)."""
    n = mode
    return (n - 1) * (2 * n + 1) * nu / radius**2


def damped_period(T0, damping):
    """Period [s] of a damped oscillator with undamped period T0 [s] and amplitude decay rate [1/s].

    ``T = 2 pi / sqrt(omega0^2 - damping^2)``, ``omega0 = 2 pi / T0``.  Returns ``inf``
    when the oscillator is critically or over-damped.
    """
    omega0 = 2.0 * math.pi / T0
    disc = omega0**2 - damping**2
    return 2.0 * math.pi / math.sqrt(disc) if disc > 0 else math.inf


# ------------------------------------------------------------------- shape measures
def _xy(positions):
    p = np.asarray(positions, dtype=float)
    if p.ndim != 2 or p.shape[1] < 2:
        raise ValueError(f"positions must have shape (n, d>=2), got {p.shape}")
    return p[np.all(np.isfinite(p), axis=1)]


def extents(positions):
    """Extent ``max - min`` of the particle cloud along each axis, as a tuple of floats [m]."""
    p = _xy(positions)
    return tuple(float(v) for v in p.max(axis=0) - p.min(axis=0))


def aspect_signal(positions):
    """``x_extent - y_extent`` [m] of one frame (rows with NaN are ignored)."""
    ex = extents(positions)
    return ex[0] - ex[1]


def deformation(positions):
    """Second-moment deformation ``(Ixx - Iyy) / (Ixx + Iyy)`` (dimensionless).

    ``Ixx = <(x - xc)^2>``, ``Iyy = <(y - yc)^2>`` about the centroid, using the first
    two coordinates.  Positive for a drop elongated along x, 0 for a circle; for a
    mode-2 shape ``r = R (1 + eps cos 2 theta)`` it is about ``2 eps``
    (:func:`harmonic_moment`, n = 2) and oscillates with the mode period.
    """
    p = _xy(positions)[:, :2]
    d = p - p.mean(axis=0)
    ixx, iyy = np.mean(d[:, 0] ** 2), np.mean(d[:, 1] ** 2)
    return float((ixx - iyy) / (ixx + iyy))


def deformation_series(frames):
    """``deformation`` of each frame of an array shaped (time, n, d); returns a numpy array."""
    return np.array([deformation(f) for f in np.asarray(frames, dtype=float)])


def harmonic_moment(positions, n, angle=0.0):
    """Mode-n shape moment of one 2D frame: ``sum_i Re(((z_i - c) e^{-i alpha})^n) / sum_i |z_i - c|^n``.

    ``z = x + i y``, ``c`` the centroid (dimensionless), ``angle`` alpha (rad) the
    mode's axis. For the filled shape ``r = R (1 + eps cos(n (theta - alpha)))``
    it is ``(n + 2) eps / 2`` to first order in eps (the integrals of
    ``r^n cos(n theta)`` and ``r^n`` over the area), so it oscillates with the
    mode-n period; for n = 2 and alpha = 0 it is ``deformation``.
    """
    p = _xy(positions)[:, :2]
    z = (p[:, 0] - p[:, 0].mean()) + 1j * (p[:, 1] - p[:, 1].mean())
    if angle != 0.0:
        z = z * complex(math.cos(angle), -math.sin(angle))
    zn = z ** n
    return float(zn.real.sum() / np.abs(zn).sum())


def relative_amplitude(signal_amplitude, mode, dim):
    """Radial perturbation eps of ``r = R (1 + eps Y_n)`` from the amplitude of its shape signal.

    2D, :func:`harmonic_moment` (``deformation`` for n = 2): signal = (n + 2) eps / 2.
    3D, mode 2 about the x axis (``Y_2 = P_2(cos theta)``), ``deformation``
    (Ixx - Iyy)/(Ixx + Iyy): signal = 3 eps / 2 (the integrals of
    ``r^2 P_2`` and of ``r^2 (cos^2 theta + sin^2 theta / 2)`` over the ball).
    """
    if dim == 2:
        return 2.0 * signal_amplitude / (mode + 2)
    if mode != 2:
        raise ValueError(f"the 3D deformation signal reads mode 2 only, not mode {mode}")
    return 2.0 * signal_amplitude / 3.0


# ------------------------------------------------------------------------- fitting
def _n_lin(trend):
    return 2 if trend else 1


def _design(s, omega, gamma, trend):
    e = np.exp(-gamma * s)
    cols = [np.ones_like(s)] + ([s] if trend else [])
    cols += [e * np.cos(omega * s), e * np.sin(omega * s)]
    return np.column_stack(cols)


def _linear_solve(s, y, omega, gamma, trend):
    X = _design(s, omega, gamma, trend)
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = y - X @ coef
    return coef, float(r @ r)


def _model_and_jacobian(p, s, trend):
    k = _n_lin(trend)
    a, b, w, g = p[k:]
    e = np.exp(-g * s)
    cs, sn = np.cos(w * s), np.sin(w * s)
    osc = e * (a * cs + b * sn)
    f = p[0] + (p[1] * s if trend else 0.0) + osc
    cols = [np.ones_like(s)] + ([s] if trend else [])
    cols += [e * cs, e * sn, e * s * (b * cs - a * sn), -s * osc]
    return f, np.column_stack(cols)


def _levenberg_marquardt(p, s, y, trend, max_iter=200, tol=1e-12):
    """Minimise ||y - f(p)||^2; returns (p, rss, J at the optimum)."""
    f, J = _model_and_jacobian(p, s, trend)
    r = y - f
    cost = float(r @ r)
    lam = 1e-3
    for _ in range(max_iter):
        A = J.T @ J
        grad = J.T @ r
        try:
            step = np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-12), grad)
        except np.linalg.LinAlgError:
            lam *= 10.0
            continue
        p_new = p + step
        with np.errstate(over="ignore", invalid="ignore"):  # a rejected trial step may overflow
            f_new, J_new = _model_and_jacobian(p_new, s, trend)
        r_new = y - f_new
        cost_new = float(r_new @ r_new)
        if np.isfinite(cost_new) and cost_new < cost:
            converged = cost - cost_new <= tol * max(cost, 1e-300)
            p, J, r, cost = p_new, J_new, r_new, cost_new
            lam = max(lam / 3.0, 1e-12)
            if converged:
                break
        else:
            lam *= 4.0
            if lam > 1e12:
                break
    return p, cost, J


def _detrend(s, y):
    X = np.column_stack([np.ones_like(s), s])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = y - X @ coef
    return r, float(r @ r)


def _zero_crossing_omega(s, d):
    """Angular frequency (scaled time) from hysteresis zero crossings, or None."""
    h = 0.2 * np.std(d)
    idx = np.flatnonzero(np.abs(d) > h)
    if idx.size < 2:
        return None
    sign = np.sign(d[idx])
    flips = np.flatnonzero(sign[1:] != sign[:-1])
    if flips.size < 2:
        return None
    times = []
    for k in flips:  # last strong sample before, first strong sample after the crossing
        i0, i1 = idx[k], idx[k + 1]
        seg = d[i0 : i1 + 1]
        j = np.flatnonzero(np.sign(seg[1:]) != np.sign(seg[:-1]))
        j = j[0] if j.size else 0
        ya, yb = seg[j], seg[j + 1]
        frac = ya / (ya - yb) if ya != yb else 0.5
        times.append(s[i0 + j] + frac * (s[i0 + j + 1] - s[i0 + j]))
    half_period = (times[-1] - times[0]) / (len(times) - 1)
    return math.pi / half_period if half_period > 0 else None


def _fft_omega(s, d):
    """Angular frequency (scaled time) of the FFT peak of the Hann-windowed signal."""
    n = s.size
    su = np.linspace(s[0], s[-1], n)
    du = np.interp(su, s, d) * np.hanning(n)
    nfft = 8 * int(2 ** math.ceil(math.log2(n)))
    spec = np.abs(np.fft.rfft(du, nfft))
    freq = np.fft.rfftfreq(nfft, su[1] - su[0])
    spec[freq < 0.5] = 0.0  # below half a cycle per record: not an oscillation
    k = int(np.argmax(spec))
    if spec[k] == 0.0:
        return None
    if 0 < k < spec.size - 1:  # parabolic peak interpolation
        y0, y1, y2 = spec[k - 1], spec[k], spec[k + 1]
        den = y0 - 2 * y1 + y2
        k = k + (0.5 * (y0 - y2) / den if den != 0 else 0.0)
    return 2.0 * math.pi * k / (nfft * (su[1] - su[0]))


def _initial_guess(s, y, omega0, trend):
    """Best (omega, gamma) on a coarse grid around omega0, linear parameters solved exactly."""
    best = None
    for w in omega0 * np.linspace(0.8, 1.25, 19):
        for g in np.linspace(-2.0, 8.0, 21):
            coef, rss = _linear_solve(s, y, w, g, trend)
            if best is None or rss < best[0]:
                best = (rss, np.concatenate([coef, [w, g]]))
    return best[1]


def fit_damped_oscillation(t, y, t_min=None, trend=True):
    """Fit ``y = mean + trend t + A exp(-damping t) cos(omega t + phase)`` to a time series.

    Parameters
    ----------
    t, y : 1D arrays (s, any unit); NaNs are dropped, samples are sorted by t.
    t_min : drop samples with ``t < t_min`` (initial transient).
    trend : fit the linear drift ``trend * t`` of the mean (else trend = 0).

    Returns
    -------
    dict with ``period`` [s], ``omega`` [rad/s], ``damping`` [1/s, amplitude decay
    rate], ``amplitude`` and ``phase`` (of the model written in absolute t, i.e. at
    t = 0), ``amplitude_start`` (envelope at the first fitted sample), ``mean``
    (at t = 0), ``trend`` [y/s], ``rms_residual``, ``n_periods`` (periods spanned
    by the fitted data), ``period_stderr``, ``damping_stderr`` (from the
    Gauss-Newton covariance), ``t_start``, ``t_end``, ``n_samples``.

    Raises
    ------
    ValueError if the data span fewer than 1.5 periods or contain no oscillation
    (the oscillating term removes less than half the variance about the trend).
    """
    t = np.asarray(t, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if t.shape != y.shape:
        raise ValueError(f"t and y differ in length ({t.size} vs {y.size})")
    keep = np.isfinite(t) & np.isfinite(y)
    if t_min is not None:
        keep &= t >= t_min
    order = np.argsort(t[keep], kind="stable")
    t, y = t[keep][order], y[keep][order]
    if t.size < 8:
        raise ValueError(f"need at least 8 samples to fit an oscillation, got {t.size}")

    # scaled variables: s in [0, 1], ys of unit spread
    t0, span = t[0], t[-1] - t[0]
    ybar, yscale = y.mean(), y.std()
    if span <= 0 or yscale == 0:
        raise ValueError("no oscillation: the signal is constant (or has zero time span)")
    s, ys = (t - t0) / span, (y - ybar) / yscale

    d, rss_trend = _detrend(s, ys) if trend else (ys - ys.mean(), float(np.sum((ys - ys.mean()) ** 2)))
    guesses = [w for w in (_zero_crossing_omega(s, d), _fft_omega(s, d)) if w]
    if not guesses:
        raise ValueError("no oscillation: the signal has no zero crossings about its trend")
    if max(guesses) < 2 * math.pi * MIN_PERIODS * 0.8:
        raise ValueError(
            f"the data span only ~{max(guesses) / (2 * math.pi):.2f} periods; "
            f"need at least {MIN_PERIODS} to fit an oscillation"
        )

    best = None
    for w0 in guesses:
        p, rss, J = _levenberg_marquardt(_initial_guess(s, ys, w0, trend), s, ys, trend)
        if best is None or rss < best[1]:
            best = (p, rss, J)
    p, rss, J = best

    k = _n_lin(trend)
    a, b, w_s, g_s = p[k:]
    if w_s < 0:  # cos(-w s + phi) = cos(w s - phi)
        w_s, b = -w_s, -b
    n_periods = w_s / (2 * math.pi)
    if rss > (1.0 - MIN_EXPLAINED) * rss_trend or np.hypot(a, b) == 0:
        raise ValueError(
            "no oscillation: a damped cosine explains only "
            f"{100 * (1 - rss / rss_trend):.0f}% of the variance about the trend"
        )
    if n_periods < MIN_PERIODS:
        raise ValueError(
            f"the data span only {n_periods:.2f} periods; need at least {MIN_PERIODS} to fit an oscillation"
        )

    omega, damping = w_s / span, g_s / span
    amp0 = yscale * math.hypot(a, b)
    phase0 = math.atan2(-b, a)
    slope = yscale * p[1] / span if trend else 0.0
    dof = max(t.size - p.size, 1)
    try:
        cov = np.linalg.inv(J.T @ J) * (rss / dof)
        w_err, g_err = math.sqrt(abs(cov[k + 2, k + 2])) / span, math.sqrt(abs(cov[k + 3, k + 3])) / span
    except np.linalg.LinAlgError:
        w_err = g_err = math.nan
    return {
        "period": 2 * math.pi / omega,
        "omega": omega,
        "damping": damping,
        "amplitude": amp0 * math.exp(damping * t0),
        "amplitude_start": amp0,
        "phase": float((phase0 - omega * t0 + math.pi) % (2 * math.pi) - math.pi),
        "mean": float(ybar + yscale * p[0] - slope * t0),
        "trend": slope,
        "rms_residual": yscale * math.sqrt(rss / t.size),
        "n_periods": n_periods,
        "period_stderr": 2 * math.pi / omega**2 * w_err,
        "damping_stderr": g_err,
        "t_start": float(t0),
        "t_end": float(t[-1]),
        "n_samples": int(t.size),
    }
