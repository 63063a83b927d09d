"""The sliding-mode laws of the thesis (Ch 3.3.2–3.7), elementwise: reaching functions,
surfaces, the equivalent, corrective and super-twisting controls, and the adaptation laws.

Each is a numba ufunc (any batch shape; a scalar call inside a kernel), written once; the
controller kernel of :mod:`aerialftc.systems.smc` calls them per DoF, and the tests check them
against the printed equations. Equation numbers are in each docstring:

* reaching functions σ: sgn (3.19–3.20), tanh(s/λ) (3.22), sat(s/λ) (3.23–3.24);
* surfaces: classical s = c1·e + ė (3.15), integral s = c1·e + ė + c2·∫e (3.30);
* U_eq = b⁻¹(−c1·ė − c2·e + ẍ_d − f) (3.25, 3.31), U_D = b⁻¹(−k1·σ − k2·s) (3.18);
* super-twisting (3.60–3.61), Plestan (3.37), Shtessel (3.74–3.77) and Roy (3.44–3.46)
  adaptation, and the projected Euler step that keeps adaptive gains on their side of a floor.
"""

from __future__ import annotations

import numpy as np

from aerialftc.jit import loop_njit, vectorize


# -- reaching functions (ufuncs: any batch shape; scalars inside the kernel) --------------------
@vectorize
def sign_reaching(s):
    """σ_D = sgn(s), eq 3.19–3.20 (sgn(0) = 0)."""
    return np.sign(s)


@vectorize
def tanh_reaching(s, lam):
    """σ_H = tanh(s/λ), eq 3.22."""
    return np.tanh(s / lam)


@vectorize
def sat_reaching(s, lam):
    """σ_B = sat(s): s/λ inside the boundary layer |s| < λ, sgn(s) outside, eq 3.23–3.24."""
    return min(max(s / lam, -1.0), 1.0)


REACHING_CODES = {"sgn": 0, "tanh": 1, "sat": 2}
ADAPTATION_CODES = {None: 0, "plestan": 1, "roy": 2, "shtessel": 3}


@loop_njit
def reach_by_code(kind, s, lam):
    """σ for the integer ``kind`` 0 sgn, 1 tanh, 2 sat (kernel)."""
    if kind == 0:
        return sign_reaching(s)
    if kind == 1:
        return tanh_reaching(s, lam)
    return sat_reaching(s, lam)


def reaching_function(kind: str, s, lam=None):
    """σ for ``kind`` in {"sgn", "tanh", "sat"} (3.19, 3.22, 3.23); tanh and sat need λ > 0."""
    if kind == "sgn":
        return sign_reaching(s)
    if kind in ("tanh", "sat") and (lam is None or not np.all(np.asarray(lam, dtype=float) > 0)):
        raise ValueError(f"reaching {kind!r} needs a boundary-layer width lam > 0, got {lam!r}")
    if kind == "tanh":
        return tanh_reaching(s, lam)
    if kind == "sat":
        return sat_reaching(s, lam)
    raise ValueError(f"reaching kind must be 'sgn', 'tanh' or 'sat', got {kind!r}")


# -- surfaces and control laws -------------------------------------------------------------------
@vectorize
def classical_surface(e, e_dot, c1):
    """s = c1·e + ė, eq 3.15."""
    return c1 * e + e_dot


@vectorize
def integral_surface(e, e_dot, e_integral, c1, c2):
    """s = c1·e + ė + c2·∫e dτ, eq 3.30."""
    return c1 * e + e_dot + c2 * e_integral


@vectorize
def equivalent_control_ufunc(b_inv, e, e_dot, acc_d, f, c1, c2):
    return b_inv * (-c1 * e_dot - c2 * e + acc_d - f)


def equivalent_control(b_inv, e, e_dot, acc_d, f, c1, c2=0.0):
    """U_eq = b⁻¹(−c1·ė − c2·e + ẍ_d − f(x)), eq 3.25 (c2 = 0) and the ISMC part of 3.31."""
    return equivalent_control_ufunc(b_inv, e, e_dot, acc_d, f, c1, c2)


@vectorize
def corrective_control(b_inv, s, sigma, k1, k2):
    """U_D = b⁻¹(−k1·σ − k2·s), eq 3.18; with k1 → α it is the adaptive 3.35."""
    return b_inv * (-k1 * sigma - k2 * s)


@vectorize
def super_twisting_control(s, k1, u_b):
    """The super-twisting reaching term −k1·√|s|·sgn(s) + U_B, eq 3.60 (α for k1: 3.74)."""
    return -k1 * np.sqrt(np.abs(s)) * np.sign(s) + u_b


@vectorize
def super_twisting_integral_rate(s, k2):
    """U̇_B = −k2·sgn(s), eq 3.60 (β for k2: 3.74)."""
    return -k2 * np.sign(s)


@vectorize
def plestan_gain_rate(alpha, s, eta_alpha, mu, alpha_m, eta_D):
    """α̇ of the Plestan law, eq 3.37: η_α·|s|·sgn(|s| − μ) if α > α_m, else η_D."""
    abs_s = np.abs(s)
    return eta_alpha * abs_s * np.sign(abs_s - mu) if alpha > alpha_m else eta_D


@vectorize
def shtessel_gain_rate(alpha, s, eta_alpha, mu, alpha_m, eta_D):
    """α̇ of the Shtessel law, eq 3.76: η_α·sgn(|s| − μ) if α > α_m, else η_D."""
    return eta_alpha * np.sign(np.abs(s) - mu) if alpha > alpha_m else eta_D


@vectorize
def shtessel_beta(alpha, eta_beta):
    """β = η_β·α, eq 3.77."""
    return eta_beta * alpha


@vectorize
def roy_gain(r0, r1, e):
    """α = r0 + r1·|e|, eq 3.44."""
    return r0 + r1 * np.abs(e)


@vectorize
def roy_r0_rate(r0, s, rho0):
    """ṙ0 = |s| − ρ0·r0, eq 3.45."""
    return np.abs(s) - rho0 * r0


@vectorize
def roy_r1_rate(r1, s, e, rho1):
    """ṙ1 = |s|·|e| − ρ1·r1, eq 3.46."""
    return np.abs(s) * np.abs(e) - rho1 * r1


def roy_gain_rates(r0, r1, s, e, rho0, rho1):
    """(ṙ0, ṙ1) = (|s| − ρ0·r0, |s|·|e| − ρ1·r1), eq 3.45–3.46."""
    return roy_r0_rate(r0, s, rho0), roy_r1_rate(r1, s, e, rho1)


@vectorize
def projected_euler_ufunc(value, rate, dt, floor, ceiling):
    new = value + dt * rate
    new = max(new, min(value, floor))
    return min(new, max(value, ceiling))


def projected_euler_step(value, rate, dt, floor, ceiling=np.inf):
    """value + dt·rate, never carried from ≥ floor to below it nor from ≤ ceiling to above it."""
    return projected_euler_ufunc(value, rate, dt, floor, ceiling)


__all__ = [
    "ADAPTATION_CODES",
    "REACHING_CODES",
    "equivalent_control_ufunc",
    "projected_euler_ufunc",
    "reach_by_code",
    "classical_surface",
    "corrective_control",
    "equivalent_control",
    "integral_surface",
    "plestan_gain_rate",
    "projected_euler_step",
    "reaching_function",
    "roy_gain",
    "roy_gain_rates",
    "roy_r0_rate",
    "roy_r1_rate",
    "sat_reaching",
    "shtessel_beta",
    "shtessel_gain_rate",
    "sign_reaching",
    "super_twisting_control",
    "super_twisting_integral_rate",
    "tanh_reaching",
]
