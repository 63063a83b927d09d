"""Wind: a mean wind plus Dryden turbulence (MIL-F-8785C), acting through a body drag model.

The gusts are generated once, seeded, as a table of world-frame wind velocities at a fixed
period (:func:`wind_table`), and sampled held over each period (:func:`wind_index`): the Drake
block :class:`WindDrag` and the fast engine read the same table through the same kernel
(:func:`wind_drag_into`), so both fly the same air and a seed reproduces it.

**Spectra** (MIL-F-8785C, temporal frequency ω in rad/s for a frozen field convected past the
vehicle at speed V; one-sided, ∫₀^∞ Φ dω = σ²)::

    Φ_u(ω) = σ_u² (2 L_u / π V) / (1 + (L_u ω / V)²)
    Φ_v(ω) = σ_v² (L_v / π V) (1 + 3 (L_v ω / V)²) / (1 + (L_v ω / V)²)²      (w: the same, L_w)

**Generation.** Each component is the output of its shaping filter (u: 1 / (1 + T s); v, w:
(1 + √3 T s) / (1 + T s)², T = L / V) driven by white noise, discretised exactly at the table
period h: x_{k+1} = Φ x_k + ε_k with Φ = e^{A h} and ε_k ~ N(0, P − Φ P Φᵀ), P the stationary
covariance (continuous Lyapunov equation), started from N(0, P). The sampled series therefore has
exactly the Dryden autocorrelation at the sample instants (its spectrum is the Dryden form
aliased at h; tested against the analytic PSD with a Welch estimate).

**Axes.** u lies along the mean wind's horizontal direction (world X when there is none), v is
horizontal to its left, w is up. V is ``airspeed`` when given, else the mean wind speed (a
hovering vehicle sees the field carried past it by the wind).

**Drag.** With v_rel the body-frame velocity of the vehicle relative to the air,
F_B,i = −½ ρ (C_d A)_i |v_rel,i| v_rel,i, applied at the body origin (no torque), added to the
``disturbance`` of eq 2.18. ``drag_area`` is (C_d A)_x, y, z in m²; by default C_d = 1 on the
frame's plan area 4 l_s l_f (z) and half of it sideways (x, y) — chosen, the thesis gives none.

:meth:`WindSpec.low_altitude` gives σ and L of the MIL-F-8785C low-altitude model from the wind
speed at 20 ft (6.1 m) and the height: σ_w = 0.1 W₂₀, σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4,
L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2 (h in ft, not below 10 ft).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import LeafSystem

from aerialftc.frames import quaternion_rotation_into
from aerialftc.jit import loop_njit, njit
from aerialftc.systems.disturbances import noise_index
from aerialftc.vehicles import Vehicle

AIR_DENSITY = 1.225  # kg/m³, sea level ISA
FT = 0.3048  # m


def _triple(value, name, *, positive=False):
    v = np.asarray(value, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or np.any(v < 0 if not positive else v <= 0):
        need = "positive" if positive else ">= 0"
        raise ValueError(f"wind.{name} must be three finite numbers {need}, got {value!r}")
    return tuple(float(x) for x in v)


@dataclass(frozen=True)
class WindSpec:
    """Mean wind and Dryden turbulence; see the module docstring."""

    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s, world frame (X, Y, Z)
    sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s, σ_u, σ_v, σ_w
    scale: tuple[float, float, float] = (60.0, 60.0, 2.0)  # m, L_u, L_v, L_w
    airspeed: float = 0.0  # m/s, V of the spectra; 0 = the mean wind speed
    drag_area: tuple[float, ...] = ()  # m², (C_d A)_x, y, z; () = from the frame (see module)
    density: float = AIR_DENSITY  # kg/m³
    seed: int | None = None  # None = the scenario's seed

    def __post_init__(self):
        m = np.asarray(self.mean, dtype=float)
        if m.shape != (3,) or not np.all(np.isfinite(m)):
            raise ValueError(f"wind.mean must be three finite numbers (m/s), got {self.mean!r}")
        object.__setattr__(self, "mean", tuple(float(x) for x in m))
        object.__setattr__(self, "sigma", _triple(self.sigma, "sigma"))
        object.__setattr__(self, "scale", _triple(self.scale, "scale", positive=True))
        if self.drag_area:
            object.__setattr__(self, "drag_area", _triple(self.drag_area, "drag_area"))
        if not (math.isfinite(self.airspeed) and self.airspeed >= 0):
            raise ValueError(f"wind.airspeed must be finite and >= 0, got {self.airspeed!r}")
        if not (math.isfinite(self.density) and self.density > 0):
            raise ValueError(f"wind.density must be positive, got {self.density!r}")
        if self.seed is not None and (isinstance(self.seed, bool) or int(self.seed) != self.seed
                                      or self.seed < 0):  # fmt: skip
            raise ValueError(f"wind.seed must be a non-negative integer, got {self.seed!r}")
        if self.turbulent and self.convection_speed <= 0:
            raise ValueError("wind: turbulence (sigma > 0) needs a mean wind or an airspeed > 0")

    @property
    def active(self) -> bool:
        return any(self.mean) or self.turbulent

    @property
    def turbulent(self) -> bool:
        return any(s > 0 for s in self.sigma)

    @property
    def convection_speed(self) -> float:
        """V of the spectra (m/s): ``airspeed``, else the mean wind speed."""
        return self.airspeed if self.airspeed > 0 else float(np.linalg.norm(self.mean))

    def drag_areas(self, vehicle: Vehicle) -> np.ndarray:
        """(C_d A)_x, y, z (m²): ``drag_area``, else C_d = 1 on the frame's areas."""
        if self.drag_area:
            return np.array(self.drag_area)
        plan = 4.0 * vehicle.l_s * vehicle.l_f
        return np.array([0.5 * plan, 0.5 * plan, plan])

    @classmethod
    def low_altitude(cls, w20: float, height: float, *, direction: float = 0.0, **kw) -> WindSpec:
        """MIL-F-8785C low-altitude Dryden turbulence with a mean wind of ``w20`` m/s.

        ``w20`` is the wind speed at 20 ft (m/s), ``height`` the flight height (m),
        ``direction`` the heading the wind blows towards (rad from world X).
        """
        if not (math.isfinite(w20) and w20 >= 0 and math.isfinite(height) and height > 0):
            raise ValueError(f"wind: w20 must be >= 0 and height > 0, got {w20!r}, {height!r}")
        h = max(height / FT, 10.0)  # ft
        sigma_w = 0.1 * w20
        sigma_uv = sigma_w / (0.177 + 0.000823 * h) ** 0.4
        L_uv = h / (0.177 + 0.000823 * h) ** 1.2 * FT
        mean = (w20 * math.cos(direction), w20 * math.sin(direction), 0.0)
        return cls(mean=mean, sigma=(sigma_uv, sigma_uv, sigma_w),
                   scale=(L_uv, L_uv, h * FT), **kw)  # fmt: skip


WIND_KEYS = ("mean", "sigma", "scale", "airspeed", "drag_area", "density", "seed", "w20",
             "height", "direction")  # fmt: skip


def wind_from_mapping(table: dict) -> WindSpec:
    """A WindSpec from a scenario's ``[wind]`` table; ValueError naming a bad key.

    Either ``w20`` (and ``height``, ``direction``) for the low-altitude model, or ``mean``,
    ``sigma``, ``scale`` given directly; ``airspeed``, ``drag_area``, ``density``, ``seed`` with
    either.
    """
    unknown = sorted(set(table) - set(WIND_KEYS))
    if unknown:
        near = difflib.get_close_matches(unknown[0], WIND_KEYS, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ValueError(f"unknown wind key {unknown[0]!r}{hint}; known: {', '.join(WIND_KEYS)}")
    extra = {k: table[k] for k in ("airspeed", "drag_area", "density", "seed") if k in table}
    for key in ("airspeed", "density", "w20", "height", "direction"):
        value = table.get(key, 0.0)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"wind.{key} must be a number, got {value!r}")
    if "w20" in table:
        clash = sorted({"mean", "sigma", "scale"} & set(table))
        if clash:
            raise ValueError(f"wind: give w20 (low-altitude model) or {', '.join(clash)}, not both")
        return WindSpec.low_altitude(
            float(table["w20"]),
            float(table.get("height", 2.0)),
            direction=float(table.get("direction", 0.0)),
            **extra,
        )
    for key in ("mean", "sigma", "scale"):
        if key in table:
            extra[key] = tuple(table[key]) if isinstance(table[key], list) else table[key]
    return WindSpec(**extra)


def wind_as_mapping(spec: WindSpec) -> dict:
    """The ``[wind]`` table that :func:`wind_from_mapping` reads back to ``spec``."""
    out = {"mean": list(spec.mean), "sigma": list(spec.sigma), "scale": list(spec.scale)}
    if spec.airspeed:
        out["airspeed"] = spec.airspeed
    if spec.drag_area:
        out["drag_area"] = list(spec.drag_area)
    if spec.density != AIR_DENSITY:
        out["density"] = spec.density
    if spec.seed is not None:
        out["seed"] = int(spec.seed)
    return out


# --------------------------------------------------------------------------------------------
# Dryden spectra and the seeded gust table
# --------------------------------------------------------------------------------------------
def dryden_psd(omega, sigma: float, scale: float, airspeed: float, component: str):
    """One-sided Dryden PSD (m²/s² per rad/s) of ``component`` "u", "v" or "w" at ω (rad/s)."""
    x = (scale * np.asarray(omega, dtype=float) / airspeed) ** 2
    if component == "u":
        return sigma**2 * (2.0 * scale / (math.pi * airspeed)) / (1.0 + x)
    if component in ("v", "w"):
        return sigma**2 * (scale / (math.pi * airspeed)) * (1.0 + 3.0 * x) / (1.0 + x) ** 2
    raise ValueError(f"component must be 'u', 'v' or 'w', got {component!r}")


def _shaping_filter(sigma: float, scale: float, airspeed: float, component: str, h: float):
    """(Φ, Q, P, C) of the exact discretisation at period h of the component's shaping
    filter: x_{k+1} = Φ x_k + N(0, Q), y = C x, stationary covariance P (var y = σ²)."""
    from scipy.linalg import expm, solve_continuous_lyapunov

    T = scale / airspeed
    # driving white noise of autocorrelation q δ(τ) has the one-sided PSD q / π per rad/s;
    # q = π makes the output's one-sided PSD |C (iω − A)⁻¹ B|² exactly the Dryden form
    q = math.pi
    if component == "u":
        K = sigma * math.sqrt(2.0 * scale / (math.pi * airspeed))
        A, B, C = np.array([[-1.0 / T]]), np.array([[1.0]]), np.array([[K / T]])
    else:
        K = sigma * math.sqrt(scale / (math.pi * airspeed))
        A = np.array([[0.0, 1.0], [-1.0 / T**2, -2.0 / T]])
        B = np.array([[0.0], [1.0]])
        C = (K / T**2) * np.array([[1.0, math.sqrt(3.0) * T]])
    P = solve_continuous_lyapunov(A, -q * (B @ B.T))  # A P + P Aᵀ + q B Bᵀ = 0
    Phi = expm(A * h)
    Q = P - Phi @ P @ Phi.T
    Q = 0.5 * (Q + Q.T)
    return Phi, Q, P, C


@njit
def _linear_recursion(Phi, L_Q, x0, eps, C, out):
    """y_k = C x_k, x_{k+1} = Φ x_k + L_Q ε_k (kernel; ``out`` (n,))."""
    x = x0.copy()
    nx = x.size
    tmp = np.empty(nx)
    for k in range(out.size):
        acc = 0.0
        for i in range(nx):
            acc += C[0, i] * x[i]
        out[k] = acc
        for i in range(nx):
            s = 0.0
            for j in range(nx):
                s += Phi[i, j] * x[j] + L_Q[i, j] * eps[k, j]
            tmp[i] = s
        x[:] = tmp


def dryden_series(sigma, scale, airspeed, component, *, period, n, rng) -> np.ndarray:
    """(n,) stationary Dryden turbulence samples of one component at ``period`` (m/s)."""
    if sigma == 0.0:
        return np.zeros(n)
    Phi, Q, P, C = _shaping_filter(sigma, scale, airspeed, component, period)
    nx = P.shape[0]
    L_P = np.linalg.cholesky(P)
    w, V = np.linalg.eigh(Q)  # Q may be close to singular: a symmetric square root
    L_Q = V @ np.diag(np.sqrt(np.maximum(w, 0.0)))
    x0 = L_P @ rng.standard_normal(nx)
    eps = rng.standard_normal((n, nx))
    out = np.empty(n)
    _linear_recursion(Phi, np.ascontiguousarray(L_Q), x0, eps, C, out)
    return out


def wind_table(spec: WindSpec, *, seed=0, period=0.001, duration=60.0) -> np.ndarray:
    """(n, 3) world-frame wind velocity (m/s), mean plus Dryden gusts, one row per ``period``.

    Row :func:`wind_index` (t) is the wind at time t (held over each period); n covers
    ``duration`` with two rows to spare. ``spec.seed`` overrides ``seed``.
    """
    if not (period > 0 and duration > 0):
        raise ValueError("wind needs period > 0 and duration > 0")
    n = int(np.ceil(duration / period)) + 2
    table = np.tile(np.asarray(spec.mean, dtype=float), (n, 1))
    if not spec.turbulent:
        return table
    rng = np.random.default_rng(spec.seed if spec.seed is not None else seed)
    V = spec.convection_speed
    uvw = np.stack(
        [dryden_series(s, L, V, c, period=period, n=n, rng=rng)
         for s, L, c in zip(spec.sigma, spec.scale, "uvw", strict=True)],
        axis=1,
    )  # fmt: skip
    heading = math.atan2(spec.mean[1], spec.mean[0]) if any(spec.mean[:2]) else 0.0
    ch, sh = math.cos(heading), math.sin(heading)
    table[:, 0] += ch * uvw[:, 0] - sh * uvw[:, 1]
    table[:, 1] += sh * uvw[:, 0] + ch * uvw[:, 1]
    table[:, 2] += uvw[:, 2]
    return table


wind_index = noise_index  # the same held-sample rule as the sensor noise table


@loop_njit
def wind_drag_into(v_W, R, wind_W, drag_area, density, force_B):
    """Body-frame drag force (N) of a body moving at ``v_W`` (world, m/s) with attitude ``R``
    (body → world) in air moving at ``wind_W``: −½ ρ (C_d A)_i |v_rel,i| v_rel,i (kernel)."""
    for i in range(3):
        v = 0.0
        for j in range(3):
            v += R[j, i] * (v_W[j] - wind_W[j])
        force_B[i] = -0.5 * density * drag_area[i] * abs(v) * v


def wind_drag(v_W, R, wind_W, drag_area, density=AIR_DENSITY) -> np.ndarray:
    """:func:`wind_drag_into` for one body (numpy in, (3,) out)."""
    out = np.empty(3)
    wind_drag_into(np.asarray(v_W, float), np.ascontiguousarray(R, dtype=float),
                   np.asarray(wind_W, float), np.asarray(drag_area, float), float(density),
                   out)  # fmt: skip
    return out


class WindDrag(LeafSystem):
    """Wind drag as a body-frame ``disturbance`` (6: force, zero torque) from the plant state.

    Input port ``plant_state`` (the MultibodyPlant state: quaternion, position, …, then ω_W,
    v_W, …); output ports ``disturbance`` (6) and ``wind`` (3, the world wind velocity).
    """

    def __init__(self, vehicle: Vehicle, spec: WindSpec, nq: int, nx: int, *, seed=0,
                 period=0.001, duration=60.0):  # fmt: skip
        super().__init__()
        self._table = wind_table(spec, seed=seed, period=period, duration=duration)
        self._period = float(period)
        self._area = spec.drag_areas(vehicle)
        self._rho = float(spec.density)
        self._nq = int(nq)
        self._R = np.empty((3, 3))
        self._x = self.DeclareVectorInputPort("plant_state", nx)
        self.DeclareVectorOutputPort("disturbance", 6, self._calc)
        self.DeclareVectorOutputPort("wind", 3, self._calc_wind,
                                     prerequisites_of_calc={self.time_ticket()})  # fmt: skip

    def _wind(self, context):
        return self._table[wind_index(context.get_time(), self._period, len(self._table))]

    def _calc(self, context, output):
        x = self._x.Eval(context)
        quaternion_rotation_into(x[:4], self._R)
        f = np.zeros(6)
        v_W = x[self._nq + 3 : self._nq + 6]
        wind_drag_into(v_W, self._R, self._wind(context), self._area, self._rho, f[:3])
        output.SetFromVector(f)

    def _calc_wind(self, context, output):
        output.SetFromVector(self._wind(context))


__all__ = [
    "AIR_DENSITY",
    "WIND_KEYS",
    "WindDrag",
    "WindSpec",
    "dryden_psd",
    "dryden_series",
    "wind_as_mapping",
    "wind_drag",
    "wind_drag_into",
    "wind_from_mapping",
    "wind_index",
    "wind_table",
]
