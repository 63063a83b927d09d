# ---
# jupyter:
#   jupytext:
#     formats: py:percent
# ---

# %% [markdown]
# # 1. Build the FTC diagram from the blocks and fly it with a fault
#
# `make_ftc_diagram(scenario)` wires these blocks for you; here we wire them by hand, as a
# Drake user would: the trajectory, the thesis's AISMC_ph, the mixer, the rotor lag (eq 2.88),
# the fault injector (eq 2.48) and the MultibodyPlant of LARGE_AM (quadrotor and 2-link arm).
#
# Three things the blocks expect that are easy to get wrong:
#
# * the servo's `joint_reference` is q **and** q̇ (size 2n = 4 for two joints), not q;
# * angles are the thesis's (pitch sign flipped against right-handed ZYX, `frames.PITCH_SIGN`);
#   the controller's U2..U4 use the same signs;
# * `Vehicle.mass` is the whole vehicle (quadrotor + arm); `Vehicle.m_Q` the quadrotor alone.

# %%
import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from aerialftc.controllers import preset
from aerialftc.systems.controller import SlidingModeController
from aerialftc.systems.faults import RotorFault
from aerialftc.systems.plant import add_plant, set_plant_state
from aerialftc.systems.rotors import Mixer, RotorLag, make_fault_injector
from aerialftc.systems.trajectory import Trajectory, TrajectorySource
from aerialftc.vehicles import LARGE_AM

v = LARGE_AM
print(f"mass {v.mass:.3f} kg (quadrotor m_Q {v.m_Q:.3f} kg + arm {v.mass - v.m_Q:.3f} kg)")

# %%
b = DiagramBuilder()
h = add_plant(b, v, time_step=1e-3)
hover = Trajectory.from_waypoints([0.0, 8.0], [[0.0, 0.0, 2.0, 0.0]] * 2)  # X, Y, Z, ψ
traj = b.AddNamedSystem("trajectory", TrajectorySource(hover))
gains = preset("table6.4/AISMC_ph")  # the thesis's Table 6.4 gains
ctrl = b.AddNamedSystem("controller", SlidingModeController(v, "AISMC_ph", gains, period=0.002))
mixer = b.AddNamedSystem("mixer", Mixer(v))
rotors = b.AddNamedSystem("rotors", RotorLag(v, period=1e-3))
faults = b.AddNamedSystem(
    "faults", make_fault_injector([RotorFault(rotor=1, loss=0.3, t=4.0)], vehicle=v)
)
arm = b.AddNamedSystem("arm_hold", ConstantVectorSource(np.zeros(2 * v.arm.n_dof)))  # q, q̇

b.Connect(traj.GetOutputPort("reference"), ctrl.GetInputPort("reference"))
b.Connect(h.state_output.GetOutputPort("state"), ctrl.GetInputPort("state"))
b.Connect(ctrl.GetOutputPort("control"), mixer.GetInputPort("control"))
b.Connect(mixer.GetOutputPort("rotor_speed_command"), rotors.GetInputPort("rotor_speed_command"))
b.Connect(rotors.GetOutputPort("rotor_speed"), faults.GetInputPort("rotor_speed"))
b.Connect(faults.GetOutputPort("rotor_speed"), h.rotor_forces.GetInputPort("rotor_speed"))
b.Connect(arm.get_output_port(), h.servo.GetInputPort("joint_reference"))
log = b.AddNamedSystem("log", VectorLogSink(21, 0.002))
b.Connect(h.state_output.GetOutputPort("state"), log.get_input_port())
diagram = b.Build()

# %% [markdown]
# Start at rest at the first waypoint and fly 8 s; rotor 1 loses 30 % of its speed at 4 s.

# %%
sim = Simulator(diagram)
ctx = sim.get_mutable_context()
set_plant_state(h.plant, h.plant.GetMyMutableContextFromRoot(ctx), v, [0.0, 0.0, 2.0])
sim.AdvanceTo(8.0)
rec = log.FindLog(ctx)
t, x = rec.sample_times(), rec.data().T
after = t > 4.0
print(f"largest |Z - 2| after the fault: {np.abs(x[after, 2] - 2.0).max():.3f} m")
print(
    f"largest |X|, |Y| after the fault: {np.abs(x[after, 0]).max():.3f}, "
    f"{np.abs(x[after, 1]).max():.3f} m"
)
assert np.abs(x[after, 2] - 2.0).max() < 0.3  # AISMC_ph rides out the 30 % loss

# %% [markdown]
# The same flight, wired by the library: `make_ftc_diagram(scenario)` and `simulate` (which
# also logs every signal and stops on a crash) fly `am-hover-fault`; `aerialftc fly` does the
# same from the command line.
