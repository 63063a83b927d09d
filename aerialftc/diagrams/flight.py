"""The passive / active FTC diagram, and ``simulate()`` returning a :class:`FlightLog`.

``make_ftc_diagram(scenario)`` wires (Fig 3.1 / 3.2)::

    trajectory ─> controller ─> mixer [← fdd] ─> rotors (2.88) ─> faults (2.48) ─> plant
    arm path ─> CLIK (or a joint schedule) ─> servo ─> plant arm joints;  plant.state ─> controller

and logs every signal at the control rate. ``simulate`` runs it with a divergence monitor: a
non-finite state, the vehicle below the ground (crash), or a tilt beyond 80° ends the run with a
status instead of an exception.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import ConstantVectorSource

from aerialftc.controllers.user import OPTIONAL_OUTPUTS, is_user_controller, make_user_controller
from aerialftc.diagrams.wiring import (
    FtcDiagram,
    add_arm_reference,
    add_log,
    add_neural_fdd,
    add_perfect_fdd,
    add_reduced_attitude,
    add_sensing,
    held_output,
)
from aerialftc.frames import DOF_NAMES, POSE, REF_POS, STATE_SIZE, pose_errors
from aerialftc.scenario import Scenario, resolve_gains
from aerialftc.schedules import arm_windows, attitude_trajectory, mission_trajectory
from aerialftc.systems.controller import AttitudeMissionSource, SlidingModeController
from aerialftc.systems.faults import LATCHING_KINDS, fault_schedule, stateless_effective_speeds
from aerialftc.systems.monitor import (
    COS_MAX_TILT,
    CRASH_DEPTH,
    LANDED,
    STATUS_MESSAGES,
    flight_end,
    plant_state_status,
)
from aerialftc.systems.plant import add_plant, set_plant_state
from aerialftc.systems.rotors import (
    Mixer,
    RotorLag,
    effectiveness_ratio,
    inverse_mix,
    make_fault_injector,
    mix,
)
from aerialftc.systems.trajectory import TrajectorySource


def make_ftc_diagram(scenario: Scenario, *, meshcat=None) -> FtcDiagram:
    """Build the passive (``fdd = "none"``) or active FTC diagram of ``scenario``.

    The controller block is the scenario's: a thesis SMC, Mellinger, PID, or a user controller
    ``"package.module:factory"`` (:mod:`aerialftc.controllers.user`: built by its factory and
    its ports checked here; a mismatch is one ValueError line). Every block is named
    (``"controller"``, ``"mixer"``, ``"rotors"``, ``"faults"``, ``"plant"``, …).

    Parameters
    ----------
    scenario : Scenario
        What to fly (:func:`aerialftc.scenario.load_scenario`).
    meshcat : pydrake.geometry.Meshcat, optional
        When given, a MeshcatVisualizer is added (the caller starts and records it).

    Returns
    -------
    FtcDiagram
        The built diagram and the handles :func:`simulate` needs (the plant, the scene graph,
        the loggers, the controller block, the scenario).

    Examples
    --------
    >>> from aerialftc.scenario import load_scenario
    >>> built = make_ftc_diagram(load_scenario("am-hover-fault"))
    >>> built.controller.get_name()
    'controller'
    """
    if scenario.structure == "crazyflie":  # the firmware structure of Ch 7 (Figs 7.2, 7.3)
        from aerialftc.diagrams.crazyflie import make_crazyflie_diagram

        return make_crazyflie_diagram(
            scenario, mission_trajectory(scenario), arm_windows(scenario), meshcat=meshcat
        )
    v = scenario.vehicle
    period = scenario.control_period
    b = DiagramBuilder()
    h = add_plant(b, v, time_step=scenario.time_step,
                  yaw_drag=v.yaw_drag if scenario.body_drag else 0.0)  # fmt: skip
    att_traj = attitude_trajectory(scenario)
    if att_traj is None:
        traj = b.AddNamedSystem("trajectory", TrajectorySource(mission_trajectory(scenario)))
    else:  # X, Y held at the start (not tracked), Z, ψ and φ_d, θ_d from the attitude rows
        hold = scenario.mission.waypoints[0, 1:3]
        traj = b.AddNamedSystem("trajectory", AttitudeMissionSource(att_traj, hold))
    if scenario.controller in ("Mellinger", "PID"):
        from aerialftc.systems.baselines import MellingerController, PidController

        cls = MellingerController if scenario.controller == "Mellinger" else PidController
        ctrl = b.AddNamedSystem("controller", cls(v, period=period))
    elif is_user_controller(scenario.controller):  # "package.module:factory", ports checked
        user = make_user_controller(scenario.controller, v, period, scenario.gains)
        ctrl = b.AddNamedSystem("controller", user)
    else:
        ctrl = b.AddNamedSystem(
            "controller",
            SlidingModeController(v, scenario.controller, resolve_gains(scenario), period=period),
        )
    mixer = b.AddNamedSystem("mixer", Mixer(v))
    rotors = b.AddNamedSystem(
        "rotors", RotorLag(v, period=scenario.time_step if scenario.time_step > 0 else 1e-3)
    )
    faults = b.AddNamedSystem(
        "faults", make_fault_injector(scenario.faults, vehicle=v, period=scenario.time_step or 1e-3)
    )
    b.Connect(traj.GetOutputPort("reference"), ctrl.GetInputPort("reference"))
    if att_traj is not None:
        if not ctrl.HasInputPort("attitude_command"):
            raise ValueError(f"{scenario.controller} has no altitude-and-attitude mode")
        b.Connect(traj.GetOutputPort("attitude_command"), ctrl.GetInputPort("attitude_command"))
    measured, sensed = add_sensing(b, h, scenario)
    b.Connect(measured, ctrl.GetInputPort("state"))
    control = held_output(b, ctrl, "control")  # C++ copy of the held U: no Python call
    ftc = None
    if scenario.reduced_attitude:  # the switch between the controller and the mixer
        ftc = add_reduced_attitude(b, scenario, traj.GetOutputPort("reference"), measured,
                                   control)  # fmt: skip
        control = ftc.GetOutputPort("control")
    b.Connect(control, mixer.GetInputPort("control"))
    b.Connect(
        mixer.GetOutputPort("rotor_speed_command"), rotors.GetInputPort("rotor_speed_command")
    )
    b.Connect(rotors.GetOutputPort("rotor_speed"), faults.GetInputPort("rotor_speed"))
    b.Connect(faults.GetOutputPort("rotor_speed"), h.rotor_forces.GetInputPort("rotor_speed"))
    # logged as ports; rotor_command and saturated (functions of logged signals at the same
    # instant), effectiveness and control_actual (of the logged rotor_speed at the same instant,
    # unless a lock or float fault makes them depend on every plant step) and the controller's
    # held outputs (columns of controller_state) come from the record after the flight: see
    # add_log and derived_signals
    derive_faults = not any(f.kind in LATCHING_KINDS for f in scenario.faults)
    signals = {
        "state": h.state_output.GetOutputPort("state"),
        "reference": traj.GetOutputPort("reference"),
        "rotor_speed": rotors.GetOutputPort("rotor_speed"),
    }
    if ctrl.HasOutputPort("controller_state"):  # a user controller may have none
        signals["controller_state"] = ctrl.GetOutputPort("controller_state")
    if not derive_faults:
        signals["control_actual"] = h.rotor_forces.GetOutputPort("control_actual")
        signals["effectiveness"] = faults.GetOutputPort("effectiveness")
    if not hasattr(ctrl, "held_outputs"):
        signals.update(controller_signals(b, ctrl))
    signals.update(sensed)
    # the FDD's estimate to the mixer, or through the switch (frozen at the switch instant)
    estimate_in = (mixer if ftc is None else ftc).GetInputPort("effectiveness_estimate")
    if scenario.fdd == "perfect":
        add_perfect_fdd(b, scenario, estimate_in, signals)
    elif scenario.fdd == "nn":
        add_neural_fdd(b, h, scenario, measured, control, estimate_in, signals)
    if ctrl.HasInputPort("effectiveness_estimate"):  # a user controller's optional input
        if "effectiveness_estimate" in signals:
            b.Connect(
                signals["effectiveness_estimate"], ctrl.GetInputPort("effectiveness_estimate")
            )
        else:  # no FDD: every rotor healthy
            healthy = b.AddNamedSystem("healthy_estimate", ConstantVectorSource(np.ones(4)))
            b.Connect(healthy.get_output_port(), ctrl.GetInputPort("effectiveness_estimate"))
    if ftc is not None:
        b.Connect(ftc.GetOutputPort("effectiveness_estimate"),
                  mixer.GetInputPort("effectiveness_estimate"))  # fmt: skip
        signals["ftc_state"] = ftc.GetOutputPort("ftc_state")
    add_arm_reference(b, h, scenario, arm_windows(scenario), signals)
    loggers, layout = add_log(b, signals, ctrl, period)
    visualizer = None
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer

        visualizer = MeshcatVisualizer.AddToBuilder(b, h.scene_graph, meshcat)
    diagram = b.Build()
    diagram.set_name("aerialftc")
    return FtcDiagram(
        diagram, h.plant, h.scene_graph, loggers, ctrl, scenario, visualizer, layout,
        derived_signals(v, scenario.faults if derive_faults else None, ftc=ftc is not None),
    )  # fmt: skip


def controller_signals(builder, ctrl) -> dict:
    """The logged ``control``, ``sliding_surface`` (6) and ``attitude_reference`` (2: φ_d, θ_d)
    of a controller without ``held_outputs()``: its own ports, or zeros (a C++ constant source)
    for an optional one a user controller does not have (:mod:`aerialftc.controllers.user`)."""
    out = {}
    for name, size in (("control", 4), *OPTIONAL_OUTPUTS.items()):
        if ctrl.HasOutputPort(name) or name == "control":
            out[name] = ctrl.GetOutputPort(name)
        else:
            zeros = builder.AddNamedSystem(f"{name}_zero", ConstantVectorSource(np.zeros(size)))
            out[name] = zeros.get_output_port()
    return out


def derived_signals(vehicle, faults=None, *, ftc: bool = False) -> dict:
    """Logged signals that are functions of other logged ones at the same instant, computed
    from the record after the flight by the block's own function, with the arithmetic of the
    ports ``mixer.rotor_speed_command`` and ``mixer.saturated`` (inverse mixer and fault
    compensation of ``control`` and ``effectiveness_estimate``): they cost nothing per step.
    With ``faults`` (a schedule without lock or float faults, whose effect is a function of the
    instant and the lagged speed) also ``effectiveness`` and ``control_actual``: the fault
    kernel on the logged ``rotor_speed`` at its instants, then the ratio
    (``faults.effectiveness``) and eq 2.47 (``rotor_forces.control_actual``). With ``ftc``
    (the reduced-attitude switch, :mod:`aerialftc.systems.reduced_attitude`) ``control`` is
    first replaced by the switch's output: the controller's U until the logged ``ftc_state``
    says the switch fired, its held U after; the mixer's estimate is then the one it froze."""

    def mixer(t, sig):
        est = sig.get("effectiveness_estimate")
        if ftc and est is not None:  # past the switch: the estimate it froze
            from aerialftc.systems.ftc_kernel import ESTIMATE_SLICE

            fs = sig["ftc_state"]
            est = np.where(fs[:, 0:1] > 0.5, fs[:, ESTIMATE_SLICE], est)
        return inverse_mix(sig["control"], vehicle, est)

    out = {}
    if ftc:
        from aerialftc.systems.ftc_kernel import U_SLICE

        def switched(t, sig):
            fs = sig["ftc_state"]
            return np.where(fs[:, 0:1] > 0.5, fs[:, U_SLICE], sig["control"])

        out["control"] = switched
    out |= {
        "rotor_command": lambda t, sig: mixer(t, sig)[0],
        "saturated": lambda t, sig: mixer(t, sig)[1].astype(float),
    }
    if faults is not None:
        sched = fault_schedule(faults)

        def effective(t, sig):
            return stateless_effective_speeds(t, sig["rotor_speed"], sched,
                                              omega_max=float(vehicle.omega_max),
                                              T_down=float(vehicle.T_c_down))  # fmt: skip

        out["effectiveness"] = lambda t, sig: effectiveness_ratio(sig["rotor_speed"],
                                                                 effective(t, sig))
        out["control_actual"] = lambda t, sig: mix(effective(t, sig), vehicle)
    return out


@dataclass
class FlightLog:
    """Everything a flight recorded, sampled at the control rate. ``signals[name]`` is (N, n)."""

    t: np.ndarray
    signals: dict
    status: str  # "completed" | "crashed" | "diverged" | "error" | "interrupted"
    message: str
    sim_time_s: float
    wall_time_s: float
    controller_state_names: list = field(default_factory=list)

    def save(self, path) -> None:
        """An ``.npz`` (deflate at level 1: what np.savez_compressed writes at its default level
        6, read back by np.load alike, in a fraction of the time on a long flight's log)."""
        import zipfile

        arrays = {
            "t": self.t,
            "status": np.asarray(self.status),
            "message": np.asarray(self.message),
            "sim_time_s": np.asarray(self.sim_time_s),
            "wall_time_s": np.asarray(self.wall_time_s),
            "controller_state_names": np.array(self.controller_state_names),
            **{f"signal_{k}": np.asarray(v) for k, v in self.signals.items()},
        }
        path = str(path)
        if not path.endswith(".npz"):
            path += ".npz"  # as np.savez_compressed
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
            for name, a in arrays.items():
                with zf.open(name + ".npy", "w", force_zip64=True) as f:
                    np.lib.format.write_array(f, np.asanyarray(a), allow_pickle=False)

    @classmethod
    def load(cls, path) -> FlightLog:
        with np.load(path) as data:
            signals = {k[7:]: data[k] for k in data.files if k.startswith("signal_")}
            return cls(
                t=data["t"],
                signals=signals,
                status=str(data["status"]),
                message=str(data["message"]),
                sim_time_s=float(data["sim_time_s"]),
                wall_time_s=float(data["wall_time_s"]),
                controller_state_names=list(data["controller_state_names"]),
            )

    def tracking_error(self) -> np.ndarray:
        """(N, 6) errors x − x_d for X, Y, Z, roll, pitch, yaw (yaw wrapped): the logged pose,
        reference and attitude reference through :func:`aerialftc.frames.pose_errors`."""
        return pose_errors(self.signals["state"][:, POSE], self.signals["reference"][:, REF_POS],
                           self.signals["attitude_reference"])  # fmt: skip


def _monitor(plant, plant_context, time_step, ftc=None, ftc_context=None):
    """Simulator monitor: termination on a non-finite state, a crash or an excessive tilt, and
    with the reduced-attitude switch ``ftc`` on its touchdown (status ``landed``).

    Called after every plant step (a flight ends at the step that fails, as in the fast engine,
    whose penalty uses that time); the per-step path is one compiled check on a view of the
    plant state.
    """
    state = (
        plant_context.get_discrete_state_vector()
        if time_step > 0
        else plant_context.get_continuous_state_vector()
    )
    nothing = EventStatus.DidNothing()
    view = state.get_value if hasattr(state, "get_value") else state.CopyToVector

    if ftc is not None:
        from aerialftc.systems.ftc_kernel import T_TOUCHDOWN

        held = ftc_context.get_discrete_state_vector()

    def check(root_context):
        code = plant_state_status(view(), CRASH_DEPTH, COS_MAX_TILT)
        if code:
            return EventStatus.ReachedTermination(plant, STATUS_MESSAGES[code])
        if ftc is not None and held.GetAtIndex(T_TOUCHDOWN) >= 0.0:
            return EventStatus.ReachedTermination(ftc, STATUS_MESSAGES[LANDED])
        return nothing

    return check


def simulate(
    built: FtcDiagram | Scenario,
    scenario: Scenario | None = None,
    *,
    progress: bool = False,
    chunk: float = 0.5,
    stop_on_interrupt: bool = False,
) -> FlightLog:
    """Fly a scenario and return its :class:`FlightLog`; never raises on divergence.

    A RuntimeError from Drake (e.g. a failed integrator) ends the flight ``diverged``; any other
    exception raised inside the simulation (a Drake assertion surfacing as another type, a
    numerical error in a block) ends it ``error`` with the exception named in the message.
    A discrete-plant flight ends at the last plant instant at or before the scenario's
    duration (:func:`aerialftc.systems.monitor.flight_end`, the fast engine's rule).

    Parameters
    ----------
    built : FtcDiagram or Scenario
        A diagram from :func:`make_ftc_diagram`, or a scenario (the diagram is built).
    progress : bool
        Show a tqdm progress bar in simulated seconds, updated every ``chunk`` simulated
        seconds (without it the flight is one ``AdvanceTo``).
    stop_on_interrupt : bool
        Ctrl-C (KeyboardInterrupt) ends the flight with status ``interrupted`` and returns what
        was flown, instead of propagating (the command line's ``fly``).
    """
    if isinstance(built, Scenario):
        built = make_ftc_diagram(built)
    scenario = scenario or built.scenario
    sim = Simulator(built.diagram)
    root = sim.get_mutable_context()
    plant_ctx = built.plant.GetMyMutableContextFromRoot(root)
    start = scenario.mission.waypoints[0]
    set_plant_state(built.plant, plant_ctx, scenario.vehicle, start[1:4], yaw=start[4])
    ftc = built.diagram.GetSubsystemByName("ftc_switch") if scenario.reduced_attitude else None
    monitor = _monitor(built.plant, plant_ctx, scenario.time_step, ftc,
                       ftc.GetMyContextFromRoot(root) if ftc is not None else None)  # fmt: skip
    sim.set_monitor(monitor)
    status, message = "completed", ""
    end = flight_end(scenario.duration, scenario.time_step)  # the fast engine's rule too
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=round(end, 3), unit="sim s", leave=False)
    # the end of each AdvanceTo makes the simulator re-ask every leaf for its witness functions
    # (besides the sampled plant's every step): one AdvanceTo unless a progress bar needs chunks
    step = chunk if bar is not None else end
    wall0 = time.perf_counter()
    t = 0.0
    try:
        sim.Initialize()  # inside: the first evaluations compile the kernels (a Ctrl-C there too)
        while t < end - 1e-12:
            t_next = min(t + step, end)
            sim.AdvanceTo(t_next)  # interruptible: Ctrl-C raises KeyboardInterrupt here
            if bar is not None:
                bar.update(round(t_next - t, 3))
            t = root.get_time()
            if t < t_next - 1e-9:  # the monitor stopped the run
                break
    except RuntimeError as err:
        status, message = "diverged", (str(err).splitlines() or ["RuntimeError"])[0]
    except KeyboardInterrupt:
        if not stop_on_interrupt:
            raise
        status, message = "interrupted", "interrupted (Ctrl-C)"
    except Exception as err:  # noqa: BLE001 - a failure inside the flight is its status
        status, message = "error", f"{type(err).__name__}: {(str(err).splitlines() or [''])[0]}"
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - wall0
    t = root.get_time()
    if status == "completed" and t < end - 1e-9:
        status_msg = monitor(root)
        message = status_msg.message() or "stopped early"
        status = message.split(":")[0] if message.startswith(("crashed", "landed")) else "diverged"
    signals, times = {}, None
    if built.log_layout:  # one multiplexed record (add_log)
        record = built.loggers["signals"].FindLog(root)
        data, times = record.data(), record.sample_times().copy()
        signals = {name: data[sl].T.copy() for name, sl in built.log_layout.items()}
    else:  # one sink per signal
        for name, sink in built.loggers.items():
            log = sink.FindLog(root)
            signals[name] = log.data().T.copy()
            if times is None:
                times = log.sample_times().copy()
    for name, f in built.derived.items():
        signals[name] = f(times, signals)
    names = []
    if hasattr(built.controller, "controller_state_names"):
        names = list(built.controller.controller_state_names())
    if status != "completed":
        # an exception or Ctrl-C between two loggers' publishes leaves one a sample short
        n = min(len(times), *(len(v) for v in signals.values()))
        times, signals = times[:n], {k: v[:n] for k, v in signals.items()}
        # keep the finite part of the record
        finite = np.all(np.isfinite(signals["state"]), axis=1)
        keep = np.cumprod(finite).astype(bool)
        times = times[keep]
        signals = {k: v[keep] for k, v in signals.items()}
    return FlightLog(times, signals, status, message, float(t), wall, names)


__all__ = ["DOF_NAMES", "FlightLog", "FtcDiagram", "STATE_SIZE", "make_ftc_diagram", "simulate"]
