"""The fast engine: a whole population of gain sets of one scenario flown at once, compiled.

The Drake diagram of :mod:`aerialftc.diagrams.flight` flies one gain set at a time (about 3.7 s
per 6 s flight of ``quad-tuning``). For a vehicle without an arm the same closed loop is a
handful of kernels of the functional core, each the one implementation behind a LeafSystem's
numpy function; the step loop (:func:`aerialftc.engine.step.fly_one`, numba) calls them per
particle, and ``prange`` spreads the particles over the cores. Why numba: the vectorised-numpy
version of this loop (the engine's first version) paid about 0.75 ms of fixed dispatch overhead
per 1 ms plant step whatever the population size, which made a 6,000-evaluation MOPSO (60
generations of 100) take 414 s; compiled, a particle-step costs 0.8-1.1 µs of wall time on this
2-core machine (both cores) and nothing is fixed per step, so that tuning takes about 30 s
(benchmarks/fast_engine.py). torch on the CPU has a larger per-operation overhead than numpy for
arrays this small, so it was not a candidate for the step loop.

* controller: :func:`aerialftc.systems.smc.smc_step` (the kernel of ``smc_update``) at the
  control period, held output, the initial state of :func:`~aerialftc.systems.smc.initial_state`,
  hover thrust held before the first update (as
  :class:`~aerialftc.systems.controller.SlidingModeController`);
* rotors: :func:`~aerialftc.systems.rotors.inverse_mix_into` (2.47, clipped), the lag
  :func:`~aerialftc.systems.rotors.rotor_lag_step` (2.88) and the faults: loss of
  effectiveness and total loss as the time table f_e(t) of
  :func:`~aerialftc.systems.rotors.effectiveness_at` (2.48); with a lock-in-place, float or
  hard-over fault every kind through the FaultInjector's kernel
  :func:`aerialftc.systems.faults.apply_faults_into` at each plant instant, the lock / float
  latches updated at every step as the injector's discrete update;
* wind: the WindDrag block's seeded gust table (mean + Dryden,
  :func:`aerialftc.systems.wind.wind_table`, one per seed) and its drag
  :func:`~aerialftc.systems.wind.wind_drag_into` at the state the plant steps from, added to
  the disturbance windows' wrench;
* airframe: :func:`aerialftc.systems.reference_model.newton_euler_into` (2.81-2.85, the
  exact rigid body without an arm, rotor wrench of 2.32-2.46) with the controller's 21-element
  ``state`` from :func:`~aerialftc.systems.reference_model.reference_state_into`;
* the arm (a vehicle with one): the exact coupled floating base + arm,
  :func:`aerialftc.systems.reference_model.exact_arm_accelerations_into` (the quadrotor's
  Newton-Euler with the arm's wrench, linear in the accelerations: the mass part by composite
  rigid bodies and the bias by one RNE call of :mod:`aerialftc.systems.rne`, 2.59-2.79, then
  one Cholesky solve), driven by the joint servo
  τ = kp (q_ref − q) + kd (q̇_ref − q̇) of :class:`~aerialftc.systems.plant.JointServo`; the
  joint reference from the joint schedule (``arm_target``) or from CLIK
  (:func:`aerialftc.systems.clik.clik_step_into` with the closed-form
  :func:`~aerialftc.systems.clik.planar_kinematics_into`, 3.93-3.102, at the control instants
  from the stepped arm, as :class:`~aerialftc.systems.clik.ClikController`); with
  ``[arm_recovery]`` that reference passes through the FDD-triggered recovery's kernels
  (:mod:`aerialftc.systems.arm_recovery`, updated at the control instants from the estimate the
  mixer uses), as the diagram's ArmRecovery block;
* active FTC with the perfect FDD: the mixer divides by
  :meth:`aerialftc.fdd.perfect.PerfectFdd.estimate_at` (delay, noise) at each plant instant;
  with the neural FDD (the scenario's model as :class:`aerialftc.fdd.system.NeuralFdd` loads
  it; one_net, a merged bank, or two_net through
  :func:`aerialftc.fdd.inference.two_net_forward_into`) by clip(EMA) of the net run by
  :func:`aerialftc.fdd.inference.dense_forward_into` — the kernels the block's one-sample
  forward calls — at the control instants on the features of the measured, stepped plant
  (its last step's acceleration, as the discrete MultibodyPlant reports it), the previous
  commanded U and the arm (agreement: tests/engine/test_neural_fdd.py, 1e-14);
* mission and uncertainty: :func:`aerialftc.schedules.mission_trajectory` (or an attitude
  mission's :func:`~aerialftc.systems.controller.attitude_mission_signals`), the arm paths, and
  the faults, disturbances, sensor noise and FDD estimate of
  :mod:`aerialftc.engine.uncertainty` (one place), sampled once per scenario for all particles
  with the diagram blocks' own functions.

* the Crazyflie firmware structure of Ch 7 (``structure = "crazyflie"``): the controller's
  update is :func:`aerialftc.systems.crazyflie.crazyflie_controller_step`, the kernel the
  diagram's :class:`~aerialftc.systems.crazyflie.CrazyflieController` calls (the four-DoF SMC
  on X, Y, Z, ψ or the firmware Mellinger's position law, the firmware's attitude law
  :func:`aerialftc.systems.baselines.mellinger_attitude_into`, the commands); the rotors are
  commanded through the power distribution :func:`~aerialftc.systems.crazyflie.
  power_distribution_into` (7.1, PWM / f̂ with the perfect FDD), the PWM fault f(t_n)·PWM (the
  scenario's fault schedule, as :class:`~aerialftc.systems.crazyflie.PwmFault`) and the
  inverse of 2.86 (:func:`aerialftc.vehicles.pwm_to_speed`, at least ω_min), then the same lag
  and plant; the neural FDD there reads the held commands turned into U through 7.1 ÷ f̂, 2.86
  and 2.47 (:func:`~aerialftc.systems.crazyflie.command_to_control_into`, Fig 7.3);
  ``pwm``, ``saturated`` and ``rotor_command`` are computed from the logged commands by
  :func:`~aerialftc.systems.crazyflie.firmware_derived_signals`, as the diagram does
  (agreement: tests/engine/test_crazyflie.py, every logged signal within 1e-9 of its
  scale; the commands, in PWM units, to ~1e-14 relative).

What it refuses (one line, :func:`check_supported`): a controller outside the SMC family
(the six-DoF Mellinger and PID baselines; the firmware Mellinger of the crazyflie structure
it flies), a bank FDD model whose nets do not merge into one (different input scalings), a
lock / float / hard-over fault in the crazyflie structure (its faults scale the PWM; the
diagram refuses them too), a continuous plant, a control period that is not a whole number of
plant steps.

Timing follows the diagram's discrete events (measured against it: signals agree to 1e-13 over
the 6 s flight). At plant step n (t_n = n·h, h = ``time_step``) the discrete MultibodyPlant
steps first — the controller's update at t_n already sees its new state x_{n+1} — from the
effective rotor speeds f_e(t_n)·ω_n and the disturbance at t_n; the rotor lag steps from the
mixer of the U held at t_n; every ``control_period / time_step`` steps the controller updates
from x_{n+1} and the reference at t_n. The airframe step is Drake's semi-implicit Euler in
Drake's coordinates: world velocities v_{n+1} = v_n + h·a(x_n), ω_{n+1} = ω_n + h·α(x_n)
(a, α from the body-frame V̇, ω̇ of 2.82/2.85), then p_{n+1} = p_n + h·v_{n+1} and the
quaternion q_{n+1} = q_n + (h/2)·(0, ω_{n+1}) ⊗ q_n, read back as thesis angles through the
rotation matrix as :class:`aerialftc.systems.plant.StateOutput` does (stepping the Euler angles
and body velocities instead differs from Drake by O(h), up to 10 % in the chattering indices).
With an arm the step is the same (measured on one step of the discrete MultibodyPlant, SAP
solver, no contact: v_{n+1} = v_n + h·M(q_n)⁻¹(τ − C v + g) exactly, 1e-12), the joint rates
and angles stepped as q̇_{n+1} = q̇_n + h·q̈(x_n), q_{n+1} = q_n + h·q̇_{n+1}; the servo torque is
that of x_n and the joint reference held at t_n; CLIK updates at t_n from the arm of x_{n+1}
(the MultibodyPlant's step is an unrestricted update, before the other blocks' discrete
updates). Arm flights agree with the diagram to 1e-13 in every logged signal.
Signals are kept at the control rate, as the diagram's loggers publish them: the values held at
t_k, before that instant's updates.

A particle whose state turns non-finite, whose Z goes below −0.2 m (crash) or whose tilt passes
80° (:data:`aerialftc.systems.monitor.CRASH_DEPTH`, :data:`~aerialftc.systems.monitor.MAX_TILT`)
is frozen at that step with the diagram's status and message, by the diagram monitor's own
kernel (:func:`aerialftc.systems.monitor.plant_state_status`); the others fly on. A flight takes
:func:`~aerialftc.systems.monitor.plant_steps` steps, the diagram's rule for where it ends.

Tuning on it: :class:`aerialftc.tuning.fast.FastGainTuningProblem`. Modules:
:mod:`~aerialftc.engine.population` (the Python side, :func:`simulate_population`, :func:`fly`),
:mod:`~aerialftc.engine.step` (the compiled loop), :mod:`~aerialftc.engine.uncertainty` (faults,
disturbances, noise as tables). The engine imports neither :mod:`aerialftc.tuning` nor the studies.
"""

from aerialftc.engine.population import (
    BatchResult,
    check_supported,
    fly,
    preload,
    simulate_population,
)

__all__ = ["BatchResult", "check_supported", "fly", "preload", "simulate_population"]
