"""The Crazyflie firmware-structure FTC diagrams of Chapter 7 (Fig 7.2 passive, Fig 7.3 active).

``make_crazyflie_diagram(scenario)`` wires::

    trajectory ─> CrazyflieController ─> power distribution (7.1) [← FDD f̂: PWM / f̂]
        ─> PWM fault (desired PWM scaled, 7.3) ─> PWM → speed (2.86) ─> rotors (2.88) ─> plant
    arm schedule ─> servo ─> plant arm joints;  plant.state ─> controller

:func:`aerialftc.diagrams.flight.make_ftc_diagram` builds it for a scenario with
``controller.structure = "crazyflie"``, and :func:`aerialftc.diagrams.flight.simulate` flies it
like the six-DoF diagram. The logged signals are those of the six-DoF diagram (``control`` is
the U1..U4 the commands give with healthy rotors, ``rotor_command`` the speeds the faulty PWM
asks for, ``effectiveness`` the PWM fault factor f(t)) plus ``command`` (cmd_Z, cmd_φ, cmd_θ,
cmd_ψ) and ``pwm`` (the desired PWM of 7.1 before the fault).

The active structure's FDD estimates the PWM factor f (what the firmware fault sets) and the
power distribution divides each PWM by it: the thesis's "FDD outputs converted into control
commands using 2.47, 2.86 and 7.1" ends at the same PWM, PWM_i/f̂_i.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from aerialftc.diagrams.wiring import (
    FtcDiagram,
    add_arm_reference,
    add_log,
    add_neural_fdd,
    add_perfect_fdd,
    add_sensing,
)
from aerialftc.scenario import Scenario, resolve_gains
from aerialftc.systems.crazyflie import (
    CrazyflieController,
    PowerDistribution,
    PwmFault,
    PwmToSpeed,
    firmware_derived_signals,
)
from aerialftc.systems.plant import add_plant
from aerialftc.systems.rotors import RotorLag
from aerialftc.systems.trajectory import TrajectorySource


def make_crazyflie_diagram(
    scenario: Scenario, trajectory, arm_windows=(), *, meshcat=None
) -> FtcDiagram:
    """Build the passive (``fdd = "none"``) or active (``"perfect"``) diagram of Fig 7.2 / 7.3.

    Call it through :func:`aerialftc.diagrams.flight.make_ftc_diagram`, which passes the
    scenario's references.

    Parameters
    ----------
    scenario : Scenario
        With ``structure = "crazyflie"``; its controller a thesis SMC or ``"Mellinger"``.
    trajectory : aerialftc.systems.trajectory.Trajectory
        The X, Y, Z, ψ reference (:func:`aerialftc.diagrams.flight.mission_trajectory`).
    arm_windows : list
        The arm cycles (:func:`aerialftc.diagrams.flight.arm_windows`).
    meshcat : pydrake.geometry.Meshcat, optional
        When given, a MeshcatVisualizer is added (the caller starts and records it).
    """
    v = scenario.vehicle
    period = scenario.control_period
    b = DiagramBuilder()
    h = add_plant(b, v, time_step=scenario.time_step)
    traj = b.AddNamedSystem("trajectory", TrajectorySource(trajectory))
    gains = None if scenario.controller == "Mellinger" else resolve_gains(scenario)
    ctrl = b.AddNamedSystem(
        "controller", CrazyflieController(v, scenario.controller, gains, period=period,
                                          release=scenario.firmware)  # fmt: skip
    )
    power = b.AddNamedSystem("power_distribution",
                             PowerDistribution(saturation=ctrl.units.saturation))  # fmt: skip
    fault = b.AddNamedSystem("pwm_fault", PwmFault(scenario.faults))
    to_speed = b.AddNamedSystem("pwm_to_speed", PwmToSpeed(v))
    rotors = b.AddNamedSystem(
        "rotors", RotorLag(v, period=scenario.time_step if scenario.time_step > 0 else 1e-3)
    )
    b.Connect(traj.GetOutputPort("reference"), ctrl.GetInputPort("reference"))
    measured, sensed = add_sensing(b, h, scenario)
    b.Connect(measured, ctrl.GetInputPort("state"))
    b.Connect(ctrl.GetOutputPort("command"), power.GetInputPort("command"))
    b.Connect(power.GetOutputPort("pwm"), fault.GetInputPort("pwm"))
    b.Connect(fault.GetOutputPort("pwm"), to_speed.GetInputPort("pwm"))
    b.Connect(
        to_speed.GetOutputPort("rotor_speed_command"), rotors.GetInputPort("rotor_speed_command")
    )
    b.Connect(rotors.GetOutputPort("rotor_speed"), h.rotor_forces.GetInputPort("rotor_speed"))
    # logged as ports: what only the loop knows; the controller's held outputs and commands are
    # columns of controller_state, and pwm, saturated, effectiveness and rotor_command are
    # functions of logged signals at the same instant, computed from the record after the
    # flight by the blocks' own functions (crazyflie_derived_signals)
    signals = {
        "state": h.state_output.GetOutputPort("state"),
        "reference": traj.GetOutputPort("reference"),
        "control_actual": h.rotor_forces.GetOutputPort("control_actual"),
        "rotor_speed": rotors.GetOutputPort("rotor_speed"),
        "controller_state": ctrl.GetOutputPort("controller_state"),
    }
    signals.update(sensed)
    if scenario.fdd == "perfect":
        add_perfect_fdd(b, scenario, power.GetInputPort("effectiveness_estimate"), signals)
    elif scenario.fdd == "nn":
        add_neural_fdd(b, h, scenario, measured, ctrl.GetOutputPort("command"),
                       power.GetInputPort("effectiveness_estimate"), signals)  # fmt: skip
    elif scenario.fdd != "none":
        raise ValueError(f"fdd mode {scenario.fdd!r} is not available in the crazyflie structure")
    add_arm_reference(b, h, scenario, arm_windows, signals)
    loggers, layout = add_log(b, signals, ctrl, period)
    base = layout["controller_state"].start
    sl = ctrl.state_slice("command")
    layout["command"] = slice(base + sl.start, base + sl.stop)
    visualizer = None
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer

        visualizer = MeshcatVisualizer.AddToBuilder(b, h.scene_graph, meshcat)
    diagram = b.Build()
    diagram.set_name("aerialftc_crazyflie")
    return FtcDiagram(diagram, h.plant, h.scene_graph, loggers, ctrl, scenario, visualizer,
                      layout, crazyflie_derived_signals(v, scenario.faults,
                                                        scenario.firmware))  # fmt: skip


def crazyflie_derived_signals(vehicle, faults, release="2022.09") -> dict:
    """The logged signals computed from the record after the flight:
    :func:`aerialftc.systems.crazyflie.firmware_derived_signals` (the fast engine computes its
    logs with the same function)."""
    return firmware_derived_signals(vehicle, faults, release)


def write_cfclient_log(log, scenario: Scenario, path):
    """Write a flown log in the cfclient CSV columns ``aerialftc sysid flight`` reads.

    Columns and signs as :mod:`aerialftc.sysid.common` documents them: position (m), roll and
    pitch (deg, the thesis's pitch sign), yaw (deg, wrapped), right-handed body rates (deg/s),
    ``acc.z`` the body-z specific force of the rotors (U1 of the effective speeds over the mass,
    in g) and ``motor.m1..4`` the integer PWM the power distribution (7.1) commanded (after a
    PWM fault, what the motors received). Exact values, no sensor noise.
    """
    from aerialftc.frames import BODY_RATE, PITCH_SIGN, wrap_angle
    from aerialftc.sysid.common import write_csv
    from aerialftc.sysid.flight import FLIGHT_COLUMNS
    from aerialftc.vehicles import GRAVITY

    if "pwm" not in log.signals:
        raise ValueError("write_cfclient_log needs a flight of the crazyflie structure")
    x = log.signals["state"]
    period_ms = round(1000.0 * scenario.control_period)
    cols = {"timestamp": np.round(log.t * 1000.0 / period_ms) * period_ms}
    for j, c in enumerate(("stateEstimate.x", "stateEstimate.y", "stateEstimate.z")):
        cols[c] = x[:, j]
    cols["stabilizer.roll"] = np.degrees(x[:, 3])
    cols["stabilizer.pitch"] = np.degrees(x[:, 4])
    cols["stabilizer.yaw"] = np.degrees(wrap_angle(x[:, 5]))
    rates = x[:, BODY_RATE] * PITCH_SIGN
    for j, c in enumerate(("gyro.x", "gyro.y", "gyro.z")):
        cols[c] = np.degrees(rates[:, j])
    cols["acc.z"] = log.signals["control_actual"][:, 0] / (scenario.vehicle.mass * GRAVITY)
    pwm = np.round(log.signals["pwm"] * log.signals["effectiveness"])
    for j in range(4):
        cols[f"motor.m{j + 1}"] = pwm[:, j]
    cols = {c: cols[c] for c in FLIGHT_COLUMNS}
    fmt = {c: "%.7f" for c in FLIGHT_COLUMNS}
    fmt.update({"timestamp": "%d", **{f"motor.m{j}": "%d" for j in range(1, 5)}})
    return write_csv(path, cols, fmt)


__all__ = ["make_crazyflie_diagram", "write_cfclient_log"]
