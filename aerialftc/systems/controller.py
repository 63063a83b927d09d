"""The cascaded sliding-mode controller of the thesis (Ch 3.3.2–3.7) as a Drake LeafSystem.

A thin shell around :func:`aerialftc.systems.smc.smc_update`: a periodic discrete update (the
firmware's 500 Hz control loop by default) unpacks the held controller state, calls the pure
function once, and stores the new state together with the outputs it computed. Outputs read the
held values (zero-order hold), so no output depends directly on an input and contexts clone.

Ports
-----
inputs:  ``state`` (21, thesis coordinates, :mod:`aerialftc.frames`), ``reference`` (12) and the
optional ``attitude_command`` (6: φ_d, θ_d, φ̇_d, θ̇_d, φ̈_d, θ̈_d, thesis signs). When
``attitude_command`` is connected the controller runs altitude-and-attitude control (Ch 3.4.5,
4.5): roll and pitch track the command instead of 3.6–3.7, Z and ψ track ``reference``, and X, Y
are not controlled (their surfaces read 0).
outputs: ``control`` (4: desired U1 [N], U2, U3, U4 [N·m], thesis signs), ``sliding_surface``
(6: s for X, Y, Z, φ, θ, ψ), ``attitude_reference`` (2: φ_d, θ_d of 3.6–3.7) and
``controller_state`` (the whole discrete state; labels from :meth:`controller_state_names`).

Discrete state (one vector): held U (4) | held s (6) | held (φ_d, θ_d) (2) | ∫e (6, integral
surfaces) | α (6, Plestan / Shtessel) | r0, r1 (6 + 6, Roy) | U_B (6, super-twisting) |
attitude-filter position (2) and rate (2) | started (1). Before the first update the held U is
hover thrust (m·g, 0, 0, 0) and s, φ_d, θ_d are zero.

:class:`AttitudeMissionSource` is the matching source: from a min-snap trajectory in (Z, φ, θ, ψ)
it outputs ``reference`` (X, Y held, Z and ψ from the trajectory) and ``attitude_command``.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from aerialftc.controllers import controller_spec, default_gains
from aerialftc.frames import DOF_NAMES, REF_ACC, REF_POS, REF_VEL, REFERENCE_SIZE, STATE_SIZE
from aerialftc.systems.smc import (
    CTRL_STATE_SIZE,
    DEFAULT_FILTER_OMEGA,
    DEFAULT_MAX_TILT,
    SMC_WORK,
    SMCState,
    VehicleTerms,
    initial_state,
    pack_gains,
    smc_step,
    structure_codes,
    unpack_state,
)
from aerialftc.vehicles import GRAVITY

_HELD = (("U", ("U1", "U2", "U3", "U4")), ("s", DOF_NAMES), ("att_d", ("roll", "pitch")))


def _layout(structure):
    """(SMCState field or held name, labels) blocks of the discrete state, in order."""
    blocks = list(_HELD)
    if structure.surface == "integral":
        blocks.append(("integral", DOF_NAMES))
    if structure.adaptation in ("plestan", "shtessel"):
        blocks.append(("alpha", DOF_NAMES))
    if structure.adaptation == "roy":
        blocks += [("r0", DOF_NAMES), ("r1", DOF_NAMES)]
    if structure.super_twisting:
        blocks.append(("u_b", DOF_NAMES))
    blocks += [
        ("att_filter", ("roll", "pitch")),
        ("att_filter_rate", ("roll", "pitch")),
        ("started", ("",)),
    ]
    return blocks


class HeldStateController(LeafSystem):
    """Shell shared by every controller block: one discrete state vector holding the output.

    Subclasses set ``_gains``, ``_dt``, ``_names`` (labels of the state vector), ``_slices``
    (block name → slice), ``_xd_index`` (the discrete state group) and ``_label`` (for errors).
    """

    @property
    def gains(self):
        return self._gains

    @property
    def period(self) -> float:
        return self._dt

    def controller_state_names(self) -> list[str]:
        """Labels of the ``controller_state`` output, e.g. 'U1', 's_X', 'alpha_roll'."""
        return list(self._names)

    def state_slice(self, block: str) -> slice:
        """Where a block ('U', 's', 'att_d', 'integral', 'alpha', …) sits in the state."""
        try:
            return self._slices[block]
        except KeyError:
            raise ValueError(
                f"{self._label} has no state block {block!r}; blocks: {', '.join(self._slices)}"
            ) from None

    def _lay_out_state(self, blocks) -> None:
        """Set ``_names``, ``_slices`` and ``_size`` from (block, labels) pairs in order."""
        self._names = [f"{b}_{lab}" if lab else b for b, labels in blocks for lab in labels]
        self._slices = {}
        start = 0
        for block, labels in blocks:
            self._slices[block] = slice(start, start + len(labels))
            start += len(labels)
        self._size = start

    def _declare_ports(self, surface_block: str) -> None:
        """The common ports: inputs ``state`` and ``reference``; the periodic update; outputs
        ``control``, ``sliding_surface`` (block ``surface_block``), ``attitude_reference`` and
        ``controller_state``, all read from the held state (no direct feedthrough)."""
        self._state_port = self.DeclareVectorInputPort("state", STATE_SIZE)
        self._reference_port = self.DeclareVectorInputPort("reference", REFERENCE_SIZE)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        held = {self.xd_ticket()}
        self._held_outputs = {}
        for port, block in (
            ("control", "U"),
            ("sliding_surface", surface_block),
            ("attitude_reference", "att_d"),
        ):
            sl = self._slices[block]
            self._held_outputs[port] = sl
            self.DeclareVectorOutputPort(
                port, sl.stop - sl.start, self._copier(sl), prerequisites_of_calc=held
            )
        # the whole held state: Drake's own (C++) state output, no Python call per sample
        self.DeclareStateOutputPort("controller_state", self._xd_index)

    def held_outputs(self) -> dict[str, slice]:
        """Where each held output (``control``, ``sliding_surface``, ``attitude_reference``) sits
        in ``controller_state``: a log of that one port holds all of them."""
        return dict(self._held_outputs)

    def _copier(self, sl):
        """An output calc copying ``sl`` of the held discrete state (zero-order hold)."""

        def calc(context, output: BasicVector):
            output.SetFromVector(context.get_discrete_state(self._xd_index).value()[sl])

        return calc


class SlidingModeController(HeldStateController):
    """``SlidingModeController(vehicle, name, gains=None, *, period=1/500)``.

    Parameters
    ----------
    vehicle : aerialftc.vehicles.Vehicle
        Supplies the total mass and the body inertias of 3.13.
    name : str
        Thesis controller name (:data:`aerialftc.controllers.CONTROLLER_NAMES`).
    gains : gains dataclass, optional
        Of the type registered for ``name``; default :func:`default_gains` for the vehicle.
    period : float
        Control period, s (500 Hz, the Crazyflie attitude loop, Ch 4.5).
    max_tilt, filter_omega : float
        Guards of :func:`aerialftc.systems.smc.smc_update` (rad; rad/s).
    """

    def __init__(
        self,
        vehicle,
        name,
        gains=None,
        *,
        period=1.0 / 500.0,
        max_tilt=DEFAULT_MAX_TILT,
        filter_omega=DEFAULT_FILTER_OMEGA,
    ):
        LeafSystem.__init__(self)
        spec = controller_spec(name)
        if gains is None:
            gains = default_gains(name, vehicle.name)
        if type(gains) is not spec.gains_type:
            raise ValueError(
                f"gains for {name} must be {spec.gains_type.__name__}, got {type(gains).__name__}"
            )
        if any(np.ndim(getattr(gains, f)) != 1 for f in spec.fields):
            raise ValueError(f"gains for {name} must be one gain set (shape (6,) per field)")
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period must be positive and finite, got {period!r}")
        if not (0.0 < max_tilt < np.pi / 2):
            raise ValueError(f"max_tilt must be in (0, π/2), got {max_tilt!r}")
        if not (np.isfinite(filter_omega) and filter_omega > 0):
            raise ValueError(f"filter_omega must be positive and finite, got {filter_omega!r}")
        self._name = name
        self._label = name
        self._structure = spec.structure
        self._gains = gains
        self._packed_gains = pack_gains(gains)  # packed once: smc_update then uses it as is
        self._terms = VehicleTerms.from_vehicle(vehicle)
        self._dt = float(period)
        self._max_tilt = float(max_tilt)
        self._filter_omega = float(filter_omega)

        blocks = _layout(self._structure)
        self._lay_out_state(blocks)
        self._zero6 = np.zeros(6)

        x0 = np.zeros(self._size)
        x0[self._slices["U"]] = [self._terms.mass * GRAVITY, 0.0, 0.0, 0.0]  # hover
        init = initial_state(self._structure, gains)
        for field in SMCState._fields:
            if field in self._slices:
                x0[self._slices[field]] = np.reshape(getattr(init, field), -1)
        self._xd_index = self.DeclareDiscreteState(x0)
        # the kernel's packed controller state (smc.pack_state) ↔ the blocks of this layout
        where = unpack_state(np.arange(CTRL_STATE_SIZE, dtype=float))  # field → packed indices
        held, packed = [], []
        for field in SMCState._fields:
            if field in self._slices:
                held.extend(range(self._slices[field].start, self._slices[field].stop))
                packed.extend(np.atleast_1d(getattr(where, field)).astype(int).tolist())
        self._held_index, self._packed_index = np.array(held), np.array(packed)
        # scratch of the update (rewritten by every call, nothing carried between calls): the
        # packed state in (zeros outside the held blocks), out, and the kernel's work floats
        self._cs, self._cs_new = np.zeros(CTRL_STATE_SIZE), np.empty(CTRL_STATE_SIZE)
        self._work = np.empty(SMC_WORK)
        self._codes = structure_codes(self._structure)
        self._vt = np.array(self._terms, dtype=float)

        self._declare_ports(surface_block="s")
        self._attitude_port = self.DeclareVectorInputPort("attitude_command", 6)

    # -- public helpers --------------------------------------------------------------------------
    @property
    def controller_name(self) -> str:
        return self._name

    # -- Drake callbacks -------------------------------------------------------------------------
    def _update(self, context, discrete_state):
        # smc_update's kernel called directly on this step's arrays: the held blocks of the
        # discrete state in and out through precomputed index maps, no batching
        xd = context.get_discrete_state(self._xd_index).get_value()
        cs, cs_new = self._cs, self._cs_new
        cs[self._packed_index] = xd[self._held_index]
        has_cmd = self._attitude_port.HasValue(context)
        cmd = self._attitude_port.Eval(context) if has_cmd else self._zero6
        out = discrete_state.get_mutable_vector(self._xd_index).get_mutable_value()
        sl = self._slices
        smc_step(
            self._codes, self._vt, self._packed_gains, self._state_port.Eval(context),
            self._reference_port.Eval(context), cs, self._dt, self._max_tilt,
            self._filter_omega, has_cmd, cmd, out[sl["U"]], out[sl["s"]], out[sl["att_d"]],
            cs_new, self._work,
        )  # fmt: skip
        out[self._held_index] = cs_new[self._packed_index]


def attitude_mission_signals(trajectory, hold_xy, t: float):
    """``reference`` (12) and ``attitude_command`` (6) of an altitude-and-attitude mission at t.

    ``trajectory``'s four channels are read as (Z, φ, θ, ψ); X, Y are ``hold_xy`` (not tracked).
    """
    r = trajectory.reference_at(t)
    out = np.zeros(REFERENCE_SIZE)
    pos, vel, acc = r[REF_POS], r[REF_VEL], r[REF_ACC]
    out[REF_POS] = (hold_xy[0], hold_xy[1], pos[0], pos[3])
    out[REF_VEL] = (0.0, 0.0, vel[0], vel[3])
    out[REF_ACC] = (0.0, 0.0, acc[0], acc[3])
    return out, np.concatenate([pos[1:3], vel[1:3], acc[1:3]])


class AttitudeMissionSource(LeafSystem):
    """``AttitudeMissionSource(trajectory, hold_xy)``: references for altitude-and-attitude control.

    Parameters
    ----------
    trajectory : aerialftc.systems.trajectory.Trajectory
        Min-snap trajectory whose four channels are read as (Z, φ, θ, ψ) (thesis angles, rad).
    hold_xy : (float, float)
        X, Y (m) written into ``reference`` (not tracked: the controller leaves X, Y free).

    Ports
    -----
    outputs: ``reference`` (12: X, Y held, Z and ψ with their rates and accelerations from the
    trajectory) and ``attitude_command`` (6: φ_d, θ_d, φ̇_d, θ̇_d, φ̈_d, θ̈_d). No inputs, no state.
    """

    def __init__(self, trajectory, hold_xy):
        LeafSystem.__init__(self)
        hold = np.asarray(hold_xy, dtype=float)
        if hold.shape != (2,) or not np.all(np.isfinite(hold)):
            raise ValueError(f"hold_xy must be two finite numbers, got {hold_xy!r}")
        self._trajectory = trajectory
        self._hold = hold
        time_only = {self.time_ticket()}
        self.DeclareVectorOutputPort(
            "reference", REFERENCE_SIZE, self._calc_reference, prerequisites_of_calc=time_only
        )
        self.DeclareVectorOutputPort(
            "attitude_command", 6, self._calc_attitude, prerequisites_of_calc=time_only
        )

    @property
    def trajectory(self):
        return self._trajectory

    def _calc_reference(self, context, output: BasicVector):
        t = context.get_time()
        output.SetFromVector(attitude_mission_signals(self._trajectory, self._hold, t)[0])

    def _calc_attitude(self, context, output: BasicVector):
        t = context.get_time()
        output.SetFromVector(attitude_mission_signals(self._trajectory, self._hold, t)[1])


__all__ = ["AttitudeMissionSource", "SlidingModeController", "attitude_mission_signals"]
