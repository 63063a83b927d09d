"""Pieces of wiring shared by the FTC diagram builders (:mod:`aerialftc.diagrams.flight`, the
six-DoF structure, and :mod:`aerialftc.diagrams.crazyflie`, the Crazyflie firmware structure):
the :class:`FtcDiagram` handles, sensor noise and disturbances, the arm reference, the loggers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pydrake.systems.primitives import (
    Adder,
    Multiplexer,
    Selector,
    SelectorParams,
    VectorLogSink,
)

from aerialftc.fdd.perfect import make_perfect_fdd
from aerialftc.scenario import Scenario
from aerialftc.systems.disturbances import DisturbanceSource, SensorNoise
from aerialftc.systems.wind import WindDrag


@dataclass
class FtcDiagram:
    """A built diagram and the handles ``simulate`` needs."""

    diagram: object
    plant: object
    scene_graph: object
    loggers: dict
    controller: object
    scenario: Scenario
    meshcat_visualizer: object = None
    log_layout: dict = field(default_factory=dict)  # with add_log: name → columns of the record
    derived: dict = field(default_factory=dict)  # name → f(times, signals), after the flight


def add_sensing(builder, handles, scenario: Scenario):
    """Add the scenario's sensor noise, disturbance windows and wind.

    Returns the port of the state the controller measures (the plant's, or the noisy one) and
    the signals to log (``measured_state``, ``wind``) that these blocks add.
    """
    b, h, v = builder, handles, scenario.vehicle
    measured = h.state_output.GetOutputPort("state")
    extra = {}
    if scenario.noise.active:
        noise = b.AddNamedSystem(
            "sensor_noise",
            SensorNoise(
                scenario.noise,
                seed=scenario.seed,
                period=scenario.control_period,
                duration=scenario.duration,
            ),
        )
        b.Connect(measured, noise.GetInputPort("state"))
        measured = noise.GetOutputPort("state")
        extra["measured_state"] = measured
    disturbances = []  # body-frame wrenches summed into the rotor forces' disturbance input
    if scenario.disturbances:
        dist = b.AddNamedSystem("disturbance", DisturbanceSource(scenario.disturbances))
        disturbances.append(dist.GetOutputPort("disturbance"))
    if scenario.wind.active:
        wind = b.AddNamedSystem(
            "wind",
            WindDrag(v, scenario.wind, h.layout.nq, h.layout.nx, seed=scenario.seed,
                     period=scenario.time_step or 1e-3, duration=scenario.duration),
        )  # fmt: skip
        b.Connect(h.plant.get_state_output_port(), wind.GetInputPort("plant_state"))
        disturbances.append(wind.GetOutputPort("disturbance"))
        extra["wind"] = wind.GetOutputPort("wind")
    if len(disturbances) == 1:
        b.Connect(disturbances[0], h.rotor_forces.GetInputPort("disturbance"))
    elif disturbances:
        total = b.AddNamedSystem("disturbance_sum", Adder(len(disturbances), 6))
        for i, port in enumerate(disturbances):
            b.Connect(port, total.get_input_port(i))
        b.Connect(total.get_output_port(), h.rotor_forces.GetInputPort("disturbance"))
    return measured, extra


def add_arm_reference(builder, handles, scenario: Scenario, windows, signals: dict) -> None:
    """Wire the arm's reference (CLIK on an end-effector path, or a joint schedule through the
    arm ``windows`` of :func:`aerialftc.diagrams.flight.arm_windows`) into the plant's joint
    servo, adding its signals to ``signals``; nothing for a vehicle without an arm."""
    b, h = builder, handles
    if h.servo is None:
        return
    from aerialftc.systems.arm_motion import EndEffectorPathSource, JointScheduleSource
    from aerialftc.systems.clik import ClikController

    v, period = scenario.vehicle, scenario.control_period
    if scenario.mission.ee_target:
        path = b.AddNamedSystem("ee_path", EndEffectorPathSource(windows, vehicle=v))
        arm_ref = b.AddNamedSystem("clik", ClikController(v, period=period))
        b.Connect(path.GetOutputPort("ee_reference"), arm_ref.GetInputPort("ee_reference"))
        b.Connect(h.state_output.GetOutputPort("arm_state"), arm_ref.GetInputPort("arm_state"))
        signals["ee_reference"] = path.GetOutputPort("ee_reference")
        signals["ee_position"] = arm_ref.GetOutputPort("ee_position")
    else:
        arm_ref = b.AddNamedSystem("arm_schedule", JointScheduleSource(v, windows))
    if scenario.arm_recovery.active:  # the FDD-triggered recovery posture (8.2)
        arm_ref = add_arm_recovery(b, scenario, windows, arm_ref, signals)
    if scenario.reduced_attitude and (scenario.ftc_arm_posture or scenario.arm_recovery.active):
        # stowed at the switch: a held posture, or the recovery's posture (after its move)
        from aerialftc.systems.arm_recovery import ArmStow
        from aerialftc.systems.ftc_kernel import FTC_STATE_SIZE

        stow = ArmStow(v, move_time=scenario.arm_recovery.move_time, period=period,
                       ftc_size=FTC_STATE_SIZE)  # fmt: skip
        stow = b.AddNamedSystem("arm_stow", stow)
        b.Connect(arm_ref.GetOutputPort("joint_reference"), stow.GetInputPort("joint_reference"))
        b.Connect(signals["ftc_state"], stow.GetInputPort("ftc_state"))
        signals["recovery_state"] = stow.GetOutputPort("recovery_state")
        arm_ref = stow
    b.Connect(arm_ref.GetOutputPort("joint_reference"), h.servo.GetInputPort("joint_reference"))
    signals["arm_state"] = h.state_output.GetOutputPort("arm_state")
    signals["joint_reference"] = arm_ref.GetOutputPort("joint_reference")


def add_arm_recovery(builder, scenario: Scenario, windows, mission_reference, signals: dict):
    """Insert :class:`aerialftc.systems.arm_recovery.ArmRecovery` between the mission's joint
    reference (``mission_reference``'s ``joint_reference``) and the servo, triggered by the
    FDD's ``signals["effectiveness_estimate"]`` (wired before the arm); returns the block."""
    from aerialftc.systems.arm_recovery import ArmRecovery

    if "effectiveness_estimate" not in signals:
        raise ValueError("arm_recovery needs an FDD (fdd.mode perfect or nn) wired before the arm")
    rec = builder.AddNamedSystem(
        "arm_recovery",
        ArmRecovery(scenario.vehicle, scenario.arm_recovery, windows,
                    period=scenario.control_period),
    )  # fmt: skip
    builder.Connect(mission_reference.GetOutputPort("joint_reference"),
                    rec.GetInputPort("joint_reference"))  # fmt: skip
    builder.Connect(signals["effectiveness_estimate"], rec.GetInputPort("effectiveness_estimate"))
    signals["recovery_state"] = rec.GetOutputPort("recovery_state")
    return rec


def add_perfect_fdd(builder, scenario: Scenario, estimate_input, signals: dict) -> None:
    """Add the perfect FDD of the scenario's faults (its delay and noise) and connect its
    ``effectiveness_estimate`` to ``estimate_input`` (the compensator's input port)."""
    fdd = builder.AddNamedSystem(
        "fdd",
        make_perfect_fdd(
            scenario.faults,
            delay=scenario.fdd_delay,
            noise=scenario.fdd_noise,
            seed=scenario.seed,
            period=scenario.control_period,
            duration=scenario.duration,
            time_step=scenario.time_step,
        ),
    )
    builder.Connect(fdd.GetOutputPort("effectiveness_estimate"), estimate_input)
    signals["effectiveness_estimate"] = fdd.GetOutputPort("effectiveness_estimate")


def add_neural_fdd(builder, handles, scenario: Scenario, measured, control, estimate_input,
                   signals: dict) -> None:  # fmt: skip
    """Add the scenario's neural FDD (:meth:`aerialftc.fdd.system.NeuralFdd.from_scenario`, its
    structure's inputs): the measured state, ``control`` (the six-DoF SMC's U, or the
    Crazyflie firmware commands), the arm state; its ``effectiveness_estimate`` to
    ``estimate_input`` (the compensator's input port)."""
    from aerialftc.fdd.system import NeuralFdd

    fdd = builder.AddNamedSystem("fdd", NeuralFdd.from_scenario(scenario))
    builder.Connect(measured, fdd.GetInputPort("state"))
    builder.Connect(control, fdd.GetInputPort("command" if scenario.structure == "crazyflie"
                                              else "control"))  # fmt: skip
    if handles.servo is not None:
        builder.Connect(handles.state_output.GetOutputPort("arm_state"),
                        fdd.GetInputPort("arm_state"))  # fmt: skip
    builder.Connect(fdd.GetOutputPort("effectiveness_estimate"), estimate_input)
    signals["effectiveness_estimate"] = fdd.GetOutputPort("effectiveness_estimate")


def add_reduced_attitude(builder, scenario: Scenario, reference, measured, control):
    """Add the switch to the reduced-attitude controller
    (:class:`aerialftc.systems.reduced_attitude.ReducedAttitudeFtc`, named ``"ftc_switch"``)
    behind the primary controller's ``control`` port, reading the trajectory's ``reference``
    and the ``measured`` state; the caller connects its ``effectiveness_estimate`` (the FDD's)
    and feeds its ``control`` to the mixer. A coverage mission lands after the switch
    (``[ftc] landing``: at its take-off point or where it is); any other holds its reference.
    Returns the block."""
    from aerialftc.systems.ftc_kernel import landing_parameters
    from aerialftc.systems.reduced_attitude import ReducedAttitudeFtc

    mode = scenario.landing if scenario.mission.coverage is not None else "none"
    landing = landing_parameters(mode, scenario.mission.waypoints[0, 1:4])
    ftc = builder.AddNamedSystem(
        "ftc_switch",
        ReducedAttitudeFtc(scenario.vehicle, period=scenario.control_period, landing=landing,
                           fdd=scenario.fdd, arm_q=scenario.ftc_arm_posture),  # fmt: skip
    )
    builder.Connect(control, ftc.GetInputPort("control"))
    builder.Connect(reference, ftc.GetInputPort("reference"))
    builder.Connect(measured, ftc.GetInputPort("state"))
    return ftc


def held_output(builder, controller, name: str):
    """The port to wire for the controller's held output ``name`` (e.g. ``control``): for a
    controller with ``held_outputs()`` its columns of ``controller_state`` (Drake's state output
    port) through a C++ ``Selector`` named ``"<name>_select"`` — an exact copy, evaluated
    without a Python call and recomputed only when the controller updates (a ``Demultiplexer``
    would not do: its outputs depend on the time, so every consumer would be recomputed at
    every plant step); else the controller's own port."""
    if not hasattr(controller, "held_outputs"):
        return controller.GetOutputPort(name)
    sl = controller.held_outputs()[name]
    state = controller.GetOutputPort("controller_state")
    params = SelectorParams()
    params.inputs = [SelectorParams.InputPortParams(size=state.size())]
    params.outputs = [SelectorParams.OutputPortParams(selections=[
        SelectorParams.OutputSelection(input_port_index=0, input_offset=i)
        for i in range(sl.start, sl.stop)
    ])]  # fmt: skip
    select = builder.AddNamedSystem(f"{name}_select", Selector(params))
    builder.Connect(state, select.get_input_port())
    return select.get_output_port()


def add_log(builder, signals: dict, controller, period: float):
    """One C++ VectorLogSink at ``period`` behind one C++ Multiplexer of every named output port
    (measured: cheaper per step than a sink per signal). Returns ``({"signals": sink},
    layout)``, ``layout[name]`` the columns of the record holding signal ``name``; with a
    controller that has ``held_outputs()`` (its ``control``, ``sliding_surface`` and
    ``attitude_reference`` are columns of ``controller_state``) those are laid out too."""
    sizes = [port.size() for port in signals.values()]
    mux = builder.AddNamedSystem("log_mux", Multiplexer(sizes))
    layout, start = {}, 0
    for i, (name, port) in enumerate(signals.items()):
        builder.Connect(port, mux.get_input_port(i))
        layout[name] = slice(start, start + sizes[i])
        start += sizes[i]
    if hasattr(controller, "held_outputs") and "controller_state" in layout:
        base = layout["controller_state"].start
        for name, sl in controller.held_outputs().items():
            layout[name] = slice(base + sl.start, base + sl.stop)
    sink = builder.AddNamedSystem("log", VectorLogSink(start, period))
    builder.Connect(mux.get_output_port(), sink.get_input_port())
    return {"signals": sink}, layout


__all__ = [
    "FtcDiagram",
    "add_arm_recovery",
    "add_arm_reference",
    "add_log",
    "add_neural_fdd",
    "add_perfect_fdd",
    "add_reduced_attitude",
    "add_sensing",
    "held_output",
]
