"""Issue 27, second attempt: what the Drake diagram would give with no Python callback on the
1 ms plant step (a measurement prototype for ``flight_speed.py --cpp-plant-path``).

``install()`` patches :func:`aerialftc.systems.plant.add_plant` for the rest of the process:
the plant without sampled output ports, and the rotor wrench from Drake's own C++ systems in
place of the Python ``RotorForces`` leaf: a ``SymbolicVectorSystem`` squaring the four
effective speeds (ω_i², RPM²) into one ``Propeller`` per rotor (thrust k·ω_i² along body z at
the rotor's (x_i, y_i) read off eq 2.47's matrix, yaw moment ±c_Q·ω_i²: Propeller scales both
by its command), applied through the plant's spatial-force input; ``control_actual`` is
``MatrixGain(M)`` of ω². At zero body rate its accelerations equal the Python leaf's to
1.4e-14 (88 rad/s² scale). What it leaves out, so that its flights are *other flights* (the
cost is what is measured, not the numbers): the gyroscopic term I_r·ω_B×Ω̄ (2.45: no C++
primitive multiplies two signals) and the disturbance input (wind, disturbance windows:
accepted and dropped). The simulator monitor (a Python call per step) is replaced by none.
Everything at the control rate stays as it is.
"""

import numpy as np


def _rotor_path(builder, vehicle, plant):
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import Propeller, PropellerInfo
    from pydrake.symbolic import MakeVectorVariable
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import MatrixGain, PassThrough, SymbolicVectorSystem

    from aerialftc.systems.rotors import mixer_matrix

    M = np.asarray(mixer_matrix(vehicle))
    k = M[0, 0]
    body = plant.GetBodyByName("quadrotor").index()
    b = DiagramBuilder()
    w = MakeVectorVariable(4, "w")
    square = b.AddNamedSystem(
        "square", SymbolicVectorSystem(input=w, output=[wi * wi for wi in w])
    )
    infos = [
        PropellerInfo(body, RigidTransform([M[2, i] / k, M[1, i] / k, 0.0]), k, M[3, i])
        for i in range(4)
    ]
    prop = b.AddNamedSystem("propellers", Propeller(infos))
    b.Connect(square.get_output_port(), prop.get_command_input_port())
    control = b.AddNamedSystem("mix", MatrixGain(M))
    b.Connect(square.get_output_port(), control.get_input_port())
    dropped = b.AddNamedSystem("disturbance_dropped", PassThrough(6))
    b.ExportInput(square.get_input_port(), "rotor_speed")
    b.ExportInput(prop.get_body_poses_input_port(), "body_poses")
    b.ExportInput(dropped.get_input_port(), "disturbance")
    b.ExportOutput(prop.get_spatial_forces_output_port(), "spatial_forces")
    b.ExportOutput(control.get_output_port(), "control_actual")
    forces = builder.AddNamedSystem("rotor_forces", b.Build())
    builder.Connect(plant.get_body_poses_output_port(), forces.GetInputPort("body_poses"))
    builder.Connect(
        forces.GetOutputPort("spatial_forces"), plant.get_applied_spatial_force_input_port()
    )
    return forces


def install():
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import EventStatus

    from aerialftc.diagrams import flight
    from aerialftc.systems import plant as plant_mod
    from aerialftc.systems.plant import PlantHandles, add_state_and_servo, build_multibody

    def add_plant(builder, vehicle, *, time_step=1e-3, name="plant", **unused):
        # sampled_output_ports and yaw_drag are not used: unsampled, and no body drag
        config = MultibodyPlantConfig(time_step=time_step, use_sampled_output_ports=False)
        plant, scene_graph = AddMultibodyPlant(config, builder)
        plant.set_name(name)
        layout = build_multibody(plant, vehicle, scene_graph)
        forces = _rotor_path(builder, vehicle, plant)
        state_out, servo = add_state_and_servo(builder, vehicle, plant, layout, time_step, False)
        return PlantHandles(plant, scene_graph, layout, forces, state_out, servo)

    plant_mod.add_plant = add_plant
    flight.add_plant = add_plant
    import aerialftc.diagrams.crazyflie as cf  # noqa: F401  (the same plant builder there)

    if hasattr(cf, "add_plant"):
        cf.add_plant = add_plant
    nothing = EventStatus.DidNothing()
    orig = Simulator.set_monitor
    Simulator.set_monitor = lambda sim, monitor: orig(sim, lambda root: nothing)



def symbolic_rotor_lag(vehicle, *, period=1e-3):
    """The rotor lag (2.88) as one discrete C++ ``SymbolicVectorSystem``: x ← x + a_up·max(d, 0)
    + a_down·min(d, 0), d = u − x, the arithmetic of :class:`RotorLag`'s eight systems (bit for
    bit in :func:`main`), its default state zero (the cost measurement only)."""
    import math

    from pydrake.symbolic import MakeVectorVariable
    from pydrake.symbolic import max as smax
    from pydrake.symbolic import min as smin
    from pydrake.systems.primitives import SymbolicVectorSystem

    up = 1.0 - math.exp(-period / vehicle.T_c_up)
    down = 1.0 - math.exp(-period / vehicle.T_c_down)
    x, u = MakeVectorVariable(4, "x"), MakeVectorVariable(4, "u")
    f = [x[i] + (up * smax(u[i] - x[i], 0.0) + down * smin(u[i] - x[i], 0.0)) for i in range(4)]
    return SymbolicVectorSystem(state=x, input=u, dynamics=f, output=x, time_period=period)


def _cpu_us_per_step(parts, duration=10.0, scenario="farm-coverage"):
    """CPU µs per 1 ms step of the bare unsampled LARGE_AM plant with the plant-rate C++ parts
    named in ``parts`` ("lag", "fault", "wrench", "vdiff") fed by a constant hover command."""
    import time

    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

    from aerialftc import vehicles
    from aerialftc.scenario import load_scenario
    from aerialftc.systems.plant import build_multibody, set_plant_state, velocity_difference
    from aerialftc.systems.rotors import RotorLag, make_fault_injector

    v = vehicles.LARGE_AM
    b = DiagramBuilder()
    config = MultibodyPlantConfig(time_step=1e-3, use_sampled_output_ports=False)
    plant, scene_graph = AddMultibodyPlant(config, b)
    layout = build_multibody(plant, v, scene_graph)
    zero = b.AddSystem(ConstantVectorSource(np.zeros(layout.n_arm)))
    b.Connect(zero.get_output_port(), plant.get_actuation_input_port())
    src = b.AddSystem(ConstantVectorSource(np.full(4, v.hover_omega))).get_output_port()
    if "lag" in parts:
        lag = b.AddSystem(RotorLag(v, period=1e-3))
        b.Connect(src, lag.GetInputPort("rotor_speed_command"))
        src = lag.GetOutputPort("rotor_speed")
    if "fault" in parts:
        faults = load_scenario(scenario).faults
        fault = b.AddSystem(make_fault_injector(faults, vehicle=v, period=1e-3))
        b.Connect(src, fault.GetInputPort("rotor_speed"))
        src = fault.GetOutputPort("rotor_speed")
    if "wrench" in parts:
        b.Connect(src, _rotor_path(b, v, plant).GetInputPort("rotor_speed"))
    else:
        force = b.AddSystem(ConstantVectorSource(np.zeros(layout.nv)))
        b.Connect(force.get_output_port(), plant.get_applied_generalized_force_input_port())
        sink = b.AddSystem(VectorLogSink(4, 1.0))  # the chain is evaluated by its own updates
        b.Connect(src, sink.get_input_port())
    if "vdiff" in parts:
        change = b.AddSystem(velocity_difference(layout, 1e-3))
        b.Connect(plant.get_state_output_port(), change.get_input_port())
    sim = Simulator(b.Build())
    set_plant_state(plant, plant.GetMyMutableContextFromRoot(sim.get_mutable_context()), v,
                    [0.0, 0.0, 2.0])  # fmt: skip
    sim.Initialize()
    c0 = time.process_time()
    sim.AdvanceTo(duration)
    return (time.process_time() - c0) / duration * 1e3


def main(repeats=3):
    """The plant-rate C++ path's cost beside the bare plant, best of ``repeats`` (CPU µs per
    step), and the one-system rotor lag against :class:`RotorLag` (cost, and the same speeds)."""
    import time

    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

    from aerialftc import vehicles
    from aerialftc.systems.rotors import RotorLag

    cases = [(), ("lag",), ("fault",), ("wrench",), ("vdiff",), ("lag", "fault", "wrench", "vdiff")]
    best = {c: min(_cpu_us_per_step(c) for _ in range(repeats)) for c in cases}
    for c, us in best.items():
        print(f"{'+'.join(c) or 'bare plant':28s} {us:6.1f} CPU µs/step  (+{us - best[()]:.1f})")
    v = vehicles.LARGE_AM

    def lag_alone(symbolic, duration):
        b = DiagramBuilder()
        src = b.AddSystem(ConstantVectorSource(np.full(4, 1.2 * v.hover_omega)))
        lag = b.AddSystem(symbolic_rotor_lag(v) if symbolic else RotorLag(v, initial=np.zeros(4)))
        b.Connect(src.get_output_port(), lag.get_input_port(0))
        sink = b.AddSystem(VectorLogSink(4, 1e-3))
        b.Connect(lag.get_output_port(0), sink.get_input_port())
        sim = Simulator(b.Build())
        sim.Initialize()
        c0 = time.process_time()
        sim.AdvanceTo(duration)
        us = (time.process_time() - c0) / duration * 1e3
        return us, sink.FindLog(sim.get_context()).data()

    (a_us, a), (s_us, s) = lag_alone(False, 5.0), lag_alone(True, 5.0)
    print(f"rotor lag alone: RotorLag {a_us:.1f}, one SymbolicVectorSystem {s_us:.1f} CPU µs/step;"
          f" largest speed difference over 5 s {np.abs(a - s).max():.3g} RPM")  # fmt: skip


if __name__ == "__main__":
    main()
