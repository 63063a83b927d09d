"""Closed-loop inverse kinematics of the arm (Ch 3.8, eqs 3.93-3.102).

The arm is planar: its joint axes are all z_0 (DH Table 2.1, α_i = 0), so the end effector (the
tip of the last link, the origin of DH frame O_n) moves in the x_0-y_0 plane of the arm base frame
O_0. The translational Jacobian from the MultibodyPlant is 3 × n with a zero z_0 row; the CLIK
uses its two in-plane rows, which for the 2-DoF arm are a square Jacobian of rank 2 away from the
straight-arm singularity (q_2 = 0).

Closed loop (3.93-3.96 with the usual CLIK error feedback): the task-space command
v = ẋ_d + K (x_d − x) is mapped to joint rates by the weighted damped least-squares inverse

    J* = W⁻¹ Jᵀ (J W⁻¹ Jᵀ + λ² 1)⁻¹                                          (3.95)

with the joint-limit weighting W = W_JL (3.97-3.102), and integrated at the control rate,
q(t_{k+1}) = q(t_k) + q̇(t_k) Δt (3.94), then clipped to the joint limits as a final safeguard.
x is the end-effector position of the *measured* joint angles, so the loop is closed on the real
arm; q is the integrated joint reference sent to the servo.

Why damping matters for the weighting: for the non-redundant 2-DoF arm with λ = 0 the weighted
pseudo-inverse of the square J is J⁻¹ whatever W is. With λ > 0 a large W_i shrinks joint i's
column of J W^(-1/2), so its rate goes to zero near its limit and the other joint does what it can.

Joint-limit rule at "no change" (3.102): as printed, Δ|∂H/∂q_i| ≥ 0 turns the weight on, so a
joint that stands still — and one clipped onto its limit, where |∂H/∂q_i| ≈ 1e20 — is weighted,
cannot move, its Δ stays 0, and it never leaves the limit (from the stowed pose with one joint
on a limit the EE then stayed 3-14 cm off a target well inside the limits). Here Δ = 0 is
decided by the direction of the unweighted step: weighted only while it pushes the joint toward
the nearer limit (:func:`joint_limit_weights`).

What CLIK cannot do: it is a local (Jacobian) method, so it stays on the elbow branch it starts
on. A start with q_2 > 0 (elbow-positive) and a target whose only in-limit solution is
elbow-negative would have to pass the straight arm q_2 = 0, where the task error first grows;
the loop stops at the nearest point of its branch inside the limits instead (e.g. 3.4 cm off).
The stowed pose and the sampling motions are elbow-negative.

Floating base: the quadrotor is the arm's base (Ch 3.2, 3.8). Targets are given in the arm base
frame O_0 (the sampling motion: the plants lie below the hovering vehicle), or in the world frame
and converted with the quadrotor pose and rates from the ``state`` port (:func:`world_to_arm_base`).

Systems
-------
``ClikController(vehicle, *, gains, period=1/500, frame="base")``
    Inputs ``ee_reference`` (6: desired EE position in O_0 — or the world frame with
    ``frame="world"`` — then its velocity), ``arm_state`` (2n: q then q̇; optional, when
    unconnected the loop closes on the integrated reference), ``state`` (21, ``frame="world"``
    only). Outputs ``joint_reference`` (2n: q_ref then q̇_ref, for the JointServo) and
    ``ee_position`` (3: the actual EE position in O_0; the EE and its Jacobian by the planar
    kernel :func:`planar_kinematics_into`, which the MultibodyPlant's :class:`ArmKinematics`
    matches to rounding). Discrete state q_ref | q̇_ref | |∂H/∂q|
    (the last for the rule of 3.102), updated every ``period``; q_ref starts at the stowed pose.

The sampling motions and their sources (``EndEffectorPathSource``, ``JointScheduleSource``)
are in :mod:`aerialftc.systems.arm_motion`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from aerialftc.frames import BODY_RATE, PITCH_SIGN, STATE_SIZE, rotation_body_to_world
from aerialftc.jit import batch_rows, cholesky_solve_into, loop_njit, njit
from aerialftc.systems.plant import build_multibody
from aerialftc.vehicles import ArmParams, Vehicle

TASK_ROWS = (0, 1)  # the in-plane rows x_0, y_0 of the translational Jacobian
PLANE_TOL = 1e-3  # m, how far off the arm plane a target may lie
_DIST_FLOOR = 1e-12  # rad, keeps ∂H/∂q finite when a clipped joint sits exactly on its limit


# -- gains ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ClikGains:
    """CLIK gains.

    Attributes
    ----------
    K : float
        1/s, task-space error gain (v = ẋ_d + K e). The discrete loop needs K·Δt < 2.
    damping : float
        m, λ of the damped least-squares inverse (3.95); > 0 keeps q̇ bounded by
        ‖v‖/(2λ) at the singularity.
    joint_limit_weighting : bool
        Use W = W_JL (3.97-3.102); False gives W = 1 (plain DLS).
    """

    K: float = 20.0  # 1/s, chosen: 5 % error left after 0.15 s
    damping: float = 0.01  # m, chosen: ~1/10 of the smallest singular value of J mid-range
    joint_limit_weighting: bool = True

    def __post_init__(self):
        for name in ("K", "damping"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"ClikGains.{name} must be positive and finite, got {value!r}")
        if not isinstance(self.joint_limit_weighting, bool):
            raise ValueError(
                "ClikGains.joint_limit_weighting must be a bool, "
                f"got {self.joint_limit_weighting!r}"
            )


# -- kinematics from the MultibodyPlant ----------------------------------------------------------


class ArmKinematics:
    """Forward kinematics and the EE translational Jacobian of ``vehicle``'s arm, in O_0.

    A private MultibodyPlant built by :func:`aerialftc.systems.plant.build_multibody` with the
    quadrotor at its default (identity) pose; only the arm's joint columns of the Jacobian are
    used, and quantities are measured and expressed in the arm base frame (``joint1_parent``), so
    the base pose does not enter. The plant context is a scratch workspace: every result is a
    function of the joint angles passed in, nothing is remembered between calls.
    """

    def __init__(self, vehicle: Vehicle):
        arm = vehicle.arm
        if arm is None:
            raise ValueError(f"vehicle {vehicle.name!r} has no arm")
        self._arm = arm
        plant = MultibodyPlant(0.0)
        layout = build_multibody(plant, vehicle)
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._q_full = plant.GetPositions(self._context).copy()
        self._arm_q = np.asarray(layout.arm_q, dtype=int)
        self._arm_v = np.asarray(layout.arm_v, dtype=int)
        self._base = plant.GetFrameByName("joint1_parent")
        self._tip_frame = plant.GetBodyByName(f"link{arm.n_dof}").body_frame()
        self._tip = np.array([[arm.link_lengths[-1]], [0.0], [0.0]])  # (L_n, 0, 0) in link n

    @property
    def n(self) -> int:
        return self._arm.n_dof

    @property
    def arm(self) -> ArmParams:
        return self._arm

    def _set(self, q):
        self._q_full[self._arm_q] = q
        self._plant.SetPositions(self._context, self._q_full)

    def _one(self, fn, q, shape):
        q = np.asarray(q, dtype=float)
        if q.shape[-1:] != (self.n,):
            raise ValueError(f"q must have shape (..., {self.n}), got {q.shape}")
        flat = q.reshape(-1, self.n)
        out = np.empty((flat.shape[0],) + shape)
        for i, qi in enumerate(flat):
            self._set(qi)
            out[i] = fn()
        return out.reshape(q.shape[:-1] + shape)

    def position(self, q) -> np.ndarray:
        """EE position in O_0 (eqs 2.51-2.52 evaluated by the plant): (..., n) → (..., 3), m."""

        def fn():
            return self._plant.CalcPointsPositions(
                self._context, self._tip_frame, self._tip, self._base
            )[:, 0]

        return self._one(fn, q, (3,))

    def position_at(self, q) -> np.ndarray:
        """:meth:`position` (3,) at one configuration ``q`` (n,), without batching."""
        self._set(q)
        p = self._plant.CalcPointsPositions(self._context, self._tip_frame, self._tip, self._base)
        return p[:, 0]

    def position_and_jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`position` (3,) and :meth:`jacobian` (3, n) at one configuration ``q`` (n,),
        the plant's positions set once (the per-step path of the CLIK)."""
        self._set(q)
        p = self._plant.CalcPointsPositions(self._context, self._tip_frame, self._tip, self._base)
        J = self._plant.CalcJacobianTranslationalVelocity(
            self._context, JacobianWrtVariable.kV, self._tip_frame, self._tip,
            self._base, self._base,
        )  # fmt: skip
        return p[:, 0], J[:, self._arm_v]

    def jacobian(self, q) -> np.ndarray:
        """∂p_EE/∂q in O_0 (the J_P of 2.55-2.56): (..., n) → (..., 3, n), m/rad."""

        def fn():
            J = self._plant.CalcJacobianTranslationalVelocity(
                self._context, JacobianWrtVariable.kV, self._tip_frame, self._tip,
                self._base, self._base,
            )  # fmt: skip
            return J[:, self._arm_v]

        return self._one(fn, q, (3, self.n))


# -- pure functions ------------------------------------------------------------------------------


def weighted_dls_pinv(J, W, lam) -> np.ndarray:
    """Weighted damped least-squares inverse J* = W⁻¹ Jᵀ (J W⁻¹ Jᵀ + λ² 1)⁻¹ (eq 3.95).

    Parameters
    ----------
    J : array_like, shape (..., m, n)
    W : array_like, shape (..., n) or (..., n, n)
        Positive definite weight: its diagonal when W has one axis fewer than J, else full.
    lam : float or array_like broadcasting with the batch shape
        Damping λ (units of J). λ = 0 and W = 1 give the Moore-Penrose right inverse of a
        full-row-rank J.

    Returns
    -------
    numpy.ndarray, shape (..., n, m)

    Examples
    --------
    >>> J = np.array([[1.0, 0.0], [0.0, 2.0]])
    >>> weighted_dls_pinv(J, np.ones(2), 0.0)
    array([[1. , 0. ],
           [0. , 0.5]])
    """
    J = np.asarray(J, dtype=float)
    W = np.asarray(W, dtype=float)
    m = J.shape[-2]
    if W.ndim < J.ndim:  # the diagonal of W
        winv_jt = np.swapaxes(J, -1, -2) / W[..., :, None]  # W⁻¹ Jᵀ
    else:
        winv_jt = np.linalg.solve(W, np.swapaxes(J, -1, -2))
    lam2 = np.asarray(lam, dtype=float) ** 2
    A = J @ winv_jt + lam2[..., None, None] * np.eye(m)
    # J* = W⁻¹Jᵀ A⁻¹ = (A⁻¹ (W⁻¹Jᵀ)ᵀ)ᵀ since A is symmetric
    return np.swapaxes(np.linalg.solve(A, np.swapaxes(winv_jt, -1, -2)), -1, -2)


def joint_limit_gradient(q, q_min, q_max) -> np.ndarray:
    """∂H/∂q_i of the joint-limit function H (eqs 3.99-3.100), shape (..., n).

    Zero at mid-range and unbounded at either limit; distances are floored at 1e-12 rad so a
    joint clipped onto its limit gives a huge, finite value.
    """
    q = np.asarray(q, dtype=float)
    n = q.shape[-1]
    lo, hi = (np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=float), (n,)))
              for v in (q_min, q_max))  # fmt: skip
    (rows,), lead = batch_rows(q, widths=(n,), names=("q",))
    out = np.empty_like(rows)
    _gradient_batch(rows, lo, hi, out)
    return out.reshape(lead + (n,))


@njit
def _gradient_batch(q, lo, hi, out):
    for b in range(q.shape[0]):
        joint_limit_gradient_into(q[b], lo, hi, out[b])


def joint_limit_weights(
    q, q_min, q_max, prev_grad, qdot_free=None
) -> tuple[np.ndarray, np.ndarray]:
    """Diagonal of the joint-limit weighting W_JL (eqs 3.101-3.102) and the new |∂H/∂q|.

    W_i = 1 + |∂H/∂q_i| while |∂H/∂q_i| increases (the joint moves toward a limit), else 1
    (moving away: no penalty) — Chan & Dubey's weighted least-norm rule.

    "No change" (Δ|∂H/∂q_i| = 0: the joint stood still, was clipped onto a limit, or this is
    the first step) is where 3.102 as printed (Δ ≥ 0 → weighted) goes wrong: a joint resting on
    its limit has |∂H/∂q_i| ≈ 1e20, so it is weighted, cannot move, and its Δ stays 0 — it never
    leaves the limit, whatever the target. For Δ = 0 the direction is taken from ``qdot_free``,
    the rate the unweighted step (W = 1) would give: weighted only if it points toward the
    nearer limit (q̇_i·∂H/∂q_i > 0). Without ``qdot_free`` Δ = 0 counts as toward (as printed).

    Parameters
    ----------
    q, q_min, q_max : array_like, shape (..., n), rad
    prev_grad : array_like, shape (..., n)
        |∂H/∂q| at the previous step (the value this function returned then).
    qdot_free : array_like, shape (..., n), optional
        Joint rates of the unweighted step, deciding the joints with Δ = 0.

    Returns
    -------
    (W, grad) : the diagonal of W_JL, and |∂H/∂q| at q to pass as ``prev_grad`` next step.
    """
    q = np.asarray(q, dtype=float)
    n = q.shape[-1]
    lo, hi = (np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=float), (n,)))
              for v in (q_min, q_max))  # fmt: skip
    free = np.zeros(n) if qdot_free is None else qdot_free
    rows, lead = batch_rows(q, prev_grad, free, widths=(n, n, n),
                            names=("q", "prev_grad", "qdot_free"))  # fmt: skip
    W, grad = np.empty_like(rows[0]), np.empty_like(rows[0])
    _weights_batch(rows[0], lo, hi, rows[1], rows[2], qdot_free is not None, W, grad)
    return W.reshape(lead + (n,)), grad.reshape(lead + (n,))


@loop_njit
def joint_limit_weights_into(q, q_min, q_max, prev_grad, qdot_free, has_free, W_out, grad_out):
    """W_JL's diagonal and |∂H/∂q| (3.101-3.102) into ``W_out``, ``grad_out`` (kernel; see
    :func:`joint_limit_weights`): weighted where |∂H/∂q_i| increased, or did not change and
    ``qdot_free`` (when ``has_free``) points toward the nearer limit."""
    joint_limit_gradient_into(q, q_min, q_max, grad_out)
    for i in range(q.shape[0]):
        signed = grad_out[i]
        grad_out[i] = abs(signed)
        change = grad_out[i] - prev_grad[i]  # Δ|∂H/∂q_i|, eq 3.102
        if has_free:
            toward = change > 0.0 or (change == 0.0 and qdot_free[i] * signed > 0.0)
        else:
            toward = change >= 0.0
        W_out[i] = 1.0 + grad_out[i] if toward else 1.0


@njit
def _weights_batch(q, lo, hi, prev, free, has_free, W, grad):
    for b in range(q.shape[0]):
        joint_limit_weights_into(q[b], lo, hi, prev[b], free[b], has_free, W[b], grad[b])


@loop_njit
def _dls_rates_into(J, w_inv, lam, v, A, y, out):
    """out = W⁻¹ Jᵀ (J W⁻¹ Jᵀ + λ² 1)⁻¹ v for a diagonal W (``w_inv`` = its inverse), eq 3.95-3.96
    (kernel); ``A`` (m, m) and ``y`` (m,) are scratch."""
    m, n = J.shape[0], J.shape[1]
    for r in range(m):
        y[r] = v[r]
        for c in range(m):
            a = lam * lam if r == c else 0.0
            for i in range(n):
                a += J[r, i] * w_inv[i] * J[c, i]
            A[r, c] = a
    cholesky_solve_into(A, y)  # y ← (J W⁻¹ Jᵀ + λ² 1)⁻¹ v
    for i in range(n):
        qd = 0.0
        for r in range(m):
            qd += J[r, i] * y[r]
        out[i] = qd * w_inv[i]


@loop_njit
def planar_kinematics_into(lengths, q, p_out, J_out):
    """EE position ``p_out`` (3,) in O_0 and its translational Jacobian ``J_out`` (3, n) of the
    planar arm (DH Table 2.1: every joint axis z_0, so θ_i = q_1 + … + q_i and
    p = Σ L_i (cos θ_i, sin θ_i, 0), 2.51-2.56), kernel. The MultibodyPlant's
    :class:`ArmKinematics` gives the same to rounding (tests: 1e-12)."""
    n = q.shape[0]
    theta = 0.0
    p_out[0], p_out[1], p_out[2] = 0.0, 0.0, 0.0
    for i in range(n):
        theta += q[i]
        J_out[0, i] = -lengths[i] * np.sin(theta)  # this link's term, summed below
        J_out[1, i] = lengths[i] * np.cos(theta)
        J_out[2, i] = 0.0
        p_out[0] += J_out[1, i]
        p_out[1] -= J_out[0, i]
    for i in range(n - 2, -1, -1):  # ∂p/∂q_j = Σ_{i ≥ j} ∂(link i)/∂θ_i
        J_out[0, i] += J_out[0, i + 1]
        J_out[1, i] += J_out[1, i + 1]


@njit
def joint_limit_gradient_into(q, q_min, q_max, out):
    """∂H/∂q_i of eq 3.100 into ``out`` (kernel; see :func:`joint_limit_gradient`)."""
    for i in range(q.shape[0]):
        lo, hi = q_min[i], q_max[i]
        d_hi = max(hi - q[i], _DIST_FLOOR)
        d_lo = max(q[i] - lo, _DIST_FLOOR)
        out[i] = 0.25 * (hi - lo) ** 2 * (2.0 * q[i] - hi - lo) / (d_hi**2 * d_lo**2)


@loop_njit
def clik_step_into(q, x_d, xdot_d, x_act, J, K, lam, weighting, dt, q_min, q_max, prev_grad,
                   clip, q_out, qdot_out, grad_out, work):  # fmt: skip
    """One CLIK step (3.93-3.102) on one arm (kernel; see :func:`clik_step`).

    ``q`` (n,) integrated joint reference; ``x_d``, ``xdot_d``, ``x_act`` (m,); ``J`` (m, n);
    ``prev_grad`` (n,) |∂H/∂q| of the previous step. q̇ = W⁻¹ Jᵀ (J W⁻¹ Jᵀ + λ² 1)⁻¹ v with
    v = ẋ_d + K (x_d − x) and W = W_JL (3.101-3.102) when ``weighting``, else 1. Writes the new
    q, q̇ (consistent with the clipping) and |∂H/∂q| at ``q``; ``work``: m² + 2m + 2n floats.
    """
    m, n = x_d.shape[0], q.shape[0]
    A, v, y = (
        work[0 : m * m].reshape((m, m)),
        work[m * m : m * m + m],
        work[m * m + m : m * m + 2 * m],
    )
    w_inv, free = (
        work[m * m + 2 * m : m * m + 2 * m + n],
        work[m * m + 2 * m + n : m * m + 2 * m + 2 * n],
    )
    for r in range(m):
        v[r] = xdot_d[r] + K * (x_d[r] - x_act[r])  # closed-loop task velocity
    if weighting:
        # the unweighted rates decide the joints whose |∂H/∂q| did not change (3.102's Δ = 0)
        joint_limit_gradient_into(q, q_min, q_max, grad_out)
        same = False
        for i in range(n):
            w_inv[i] = 1.0
            if abs(grad_out[i]) == prev_grad[i]:
                same = True
        if same:
            _dls_rates_into(J, w_inv, lam, v, A, y, free)
        joint_limit_weights_into(q, q_min, q_max, prev_grad, free, same, w_inv, grad_out)
        for i in range(n):
            w_inv[i] = 1.0 / w_inv[i]
    else:
        joint_limit_gradient_into(q, q_min, q_max, grad_out)
        for i in range(n):
            grad_out[i] = abs(grad_out[i])
            w_inv[i] = 1.0
    _dls_rates_into(J, w_inv, lam, v, A, y, qdot_out)  # eq 3.96
    for i in range(n):
        q_new = q[i] + qdot_out[i] * dt  # eq 3.94
        if clip:
            q_new = min(max(q_new, q_min[i]), q_max[i])
            qdot_out[i] = (q_new - q[i]) / dt
        q_out[i] = q_new


@njit
def _clik_batch(q, x_d, xdot_d, x_act, J, K, lam, weighting, dt, q_min, q_max, prev, clip,
                q_out, qdot_out, grad_out):  # fmt: skip
    m, n = x_d.shape[1], q.shape[1]
    work = np.empty(m * m + 2 * m + 2 * n)
    for b in range(q.shape[0]):
        clik_step_into(q[b], x_d[b], xdot_d[b], x_act[b], J[b].reshape((m, n)), K, lam,
                       weighting, dt, q_min, q_max, prev[b], clip, q_out[b], qdot_out[b],
                       grad_out[b], work)  # fmt: skip


class ClikStep(NamedTuple):
    """Result of one CLIK step: the new joint reference, its rate and |∂H/∂q| at the old q."""

    q: np.ndarray  # rad
    qdot: np.ndarray  # rad/s, (q_new − q)/Δt, consistent with the clipping
    grad: np.ndarray  # |∂H/∂q| for the next step's prev_grad


def clik_step(
    q, x_d, xdot_d, x_actual, J, gains: ClikGains, dt, *, q_min, q_max, prev_grad=None,
    clip: bool = True,
) -> ClikStep:  # fmt: skip
    """One CLIK step (eqs 3.93-3.96, 3.94): q̇ = J*_W (ẋ_d + K (x_d − x)), q ← q + q̇ Δt.

    Parameters
    ----------
    q : array_like, shape (..., n)
        Integrated joint reference (rad); the weights W_JL are evaluated here.
    x_d, xdot_d, x_actual : array_like, shape (..., m)
        Desired task position and velocity, and the actual one (m, m/s); m = 2 for the planar arm.
    J : array_like, shape (..., m, n)
        Task Jacobian at the actual configuration (m/rad).
    gains : ClikGains
    dt : float
        Control period Δt (s).
    q_min, q_max : array_like, shape (n,)
        Joint limits (rad).
    prev_grad : array_like or None
        |∂H/∂q| of the previous step (None: taken equal to the current one: no change, so the
        direction of the unweighted step decides, see :func:`joint_limit_weights`).
    clip : bool
        Clip the new q to [q_min, q_max] (the final safeguard). Off only to test the weighting.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be positive and finite, got {dt!r}")
    q = np.asarray(q, dtype=float)
    n, m = q.shape[-1], np.shape(x_d)[-1]
    lo, hi = (np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=float), (n,)))
              for v in (q_min, q_max))  # fmt: skip
    if prev_grad is None:  # taken equal to the current one: no change, the free step decides
        prev_grad = np.abs(joint_limit_gradient(q, lo, hi))
    J = np.asarray(J, dtype=float)
    if J.shape[-2:] != (m, n):
        raise ValueError(f"J must have shape (..., {m}, {n}), got {J.shape}")
    rows, lead = batch_rows(
        q, x_d, xdot_d, x_actual, J.reshape(J.shape[:-2] + (m * n,)), prev_grad,
        widths=(n, m, m, m, m * n, n), names=("q", "x_d", "xdot_d", "x_actual", "J", "prev_grad"),
    )  # fmt: skip
    out = [np.empty_like(rows[0]) for _ in range(3)]
    _clik_batch(*rows[:5], float(gains.K), float(gains.damping), bool(gains.joint_limit_weighting),
                float(dt), lo, hi, rows[5], bool(clip), *out)  # fmt: skip
    return ClikStep(*(o.reshape(lead + (n,)) for o in out))


def world_to_arm_base(p_W, v_W, state, arm: ArmParams) -> tuple[np.ndarray, np.ndarray]:
    """A world-frame EE target (position, velocity) in the arm base frame O_0 of the moving base.

    With ^E R_B from the thesis angles (2.11), r_B = ^E R_Bᵀ (p_W − p_Q) and
    x_0 = ^B R_0ᵀ (r_B − ^B p_0), ẋ_0 = ^B R_0ᵀ (^E R_Bᵀ (v_W − v_Q) − ω_B × r_B), the relative
    velocity seen from the rotating body (ω_B right-handed, from the state's p, q, r).

    Parameters
    ----------
    p_W, v_W : array_like, shape (..., 3)
    state : array_like, shape (..., 21)
        The thesis ``state`` (aerialftc.frames).
    arm : ArmParams
    """
    s = np.asarray(state, dtype=float)
    if s.shape[-1] != STATE_SIZE:
        raise ValueError(f"state must have {STATE_SIZE} entries, got shape {s.shape}")
    R = rotation_body_to_world(s[..., 3:6])
    w_B = s[..., BODY_RATE] * PITCH_SIGN  # thesis q → right-handed
    r_W = np.asarray(p_W, dtype=float) - s[..., 0:3]
    r_B = np.einsum("...ji,...j->...i", R, r_W)
    rdot_B = np.einsum("...ji,...j->...i", R, np.asarray(v_W, dtype=float) - s[..., 6:9])
    rdot_B = rdot_B - np.cross(w_B, r_B)
    R_B0 = np.asarray(arm.R_B0, dtype=float)
    x0 = (r_B - np.asarray(arm.base_offset, dtype=float)) @ R_B0
    return x0, rdot_B @ R_B0


# -- Drake systems -------------------------------------------------------------------------------


class ClikController(LeafSystem):
    """CLIK (3.93-3.102) at the control rate: EE reference → joint reference for the servo.

    See the module docstring for the ports and the discrete state.
    """

    def __init__(
        self, vehicle: Vehicle, *, gains: ClikGains | None = None, period: float = 1.0 / 500.0,
        frame: str = "base",
    ):  # fmt: skip
        super().__init__()
        if vehicle.arm is None:
            raise ValueError(f"vehicle {vehicle.name!r} has no arm for CLIK")
        gains = ClikGains() if gains is None else gains
        if not isinstance(gains, ClikGains):
            raise ValueError(f"gains must be ClikGains, got {type(gains).__name__}")
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period must be positive and finite, got {period!r}")
        if not gains.K * period < 2.0:
            raise ValueError(
                f"gains.K * period must be < 2 for a stable loop, got {gains.K * period}"
            )
        if frame not in ("base", "world"):
            raise ValueError(f"frame must be 'base' or 'world', got {frame!r}")
        arm = vehicle.arm
        n = arm.n_dof
        self._n = n
        self._arm = arm
        self._gains = gains
        self._dt = float(period)
        self._frame = frame
        self._kin = ArmKinematics(vehicle)
        self._q_min = np.asarray(arm.joint_lower, dtype=float)
        self._q_max = np.asarray(arm.joint_upper, dtype=float)
        q0 = np.asarray(arm.stowed, dtype=float)
        grad0 = np.abs(joint_limit_gradient(q0, self._q_min, self._q_max))
        self._xd = self.DeclareDiscreteState(np.concatenate([q0, np.zeros(n), grad0]))
        self._rows = np.array(TASK_ROWS)
        m = len(TASK_ROWS)
        self._step = (np.empty(n), np.empty(n), np.empty(n), np.empty(m * m + 2 * m + 2 * n))
        # the EE and its Jacobian by the closed-form planar kernel (the fast engine's): the
        # MultibodyPlant's ArmKinematics (self.kinematics) gives them to rounding, at ~40 µs
        # of Drake calls per control step
        self._lengths = np.ascontiguousarray(arm.link_lengths, dtype=float)
        self._p, self._J = np.empty(3), np.empty((3, n))
        self._ee_ref = self.DeclareVectorInputPort("ee_reference", 6)
        self._arm_state = self.DeclareVectorInputPort("arm_state", 2 * n)
        self._state = self.DeclareVectorInputPort("state", STATE_SIZE) if frame == "world" else None
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "joint_reference", 2 * n, self._calc_joint_reference,
            prerequisites_of_calc={self.xd_ticket()},
        )  # fmt: skip
        self.DeclareVectorOutputPort(
            "ee_position", 3, self._calc_ee_position,
            prerequisites_of_calc={
                self.xd_ticket(), self.input_port_ticket(self._arm_state.get_index())
            },
        )  # fmt: skip

    @property
    def gains(self) -> ClikGains:
        return self._gains

    @property
    def period(self) -> float:
        return self._dt

    @property
    def kinematics(self) -> ArmKinematics:
        return self._kin

    def _actual_q(self, context, xd):
        if self._arm_state.HasValue(context):
            return self._arm_state.Eval(context)[: self._n]
        return xd[: self._n]  # unconnected: close the loop on the integrated reference

    def _desired(self, context):
        r = self._ee_ref.Eval(context)
        if self._frame == "world":
            return world_to_arm_base(r[:3], r[3:], self._state.Eval(context), self._arm)
        return r[:3], r[3:]

    def _update(self, context: Context, discrete_state) -> None:
        n, rows = self._n, self._rows
        xd = context.get_discrete_state(self._xd).get_value()
        p, J = self._p, self._J
        planar_kinematics_into(self._lengths, self._actual_q(context, xd), p, J)
        x_d, xdot_d = self._desired(context)
        g, (q, qdot, grad, work) = self._gains, self._step
        # the kernel of clik_step, called directly (its arguments were checked at construction)
        clik_step_into(xd[:n], x_d[rows], xdot_d[rows], p[rows], J[rows], float(g.K),
                       float(g.damping), bool(g.joint_limit_weighting), self._dt, self._q_min,
                       self._q_max, xd[2 * n :], True, q, qdot, grad, work)  # fmt: skip
        out = discrete_state.get_mutable_vector(self._xd).get_mutable_value()
        out[:n], out[n : 2 * n], out[2 * n :] = q, qdot, grad

    def _calc_joint_reference(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._xd).value()[: 2 * self._n])

    def _calc_ee_position(self, context: Context, output: BasicVector) -> None:
        xd = context.get_discrete_state(self._xd).value()
        planar_kinematics_into(self._lengths, self._actual_q(context, xd),
                               output.get_mutable_value(), self._J)  # fmt: skip


__all__ = [
    "ArmKinematics",
    "ClikController",
    "ClikGains",
    "ClikStep",
    "clik_step",
    "joint_limit_gradient",
    "joint_limit_weights",
    "weighted_dls_pinv",
    "world_to_arm_base",
]
