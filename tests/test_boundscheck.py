"""The compiled kernels under numba's bounds checking (NUMBA_BOUNDSCHECK=1).

A compiled kernel does not bounds-check by default: an index past a row reads neighbouring memory
(the public wrappers check shapes first, see :func:`aerialftc.jit.batch_rows`). Here a fresh
interpreter compiles every kernel again with bounds checking on (its own empty cache) and runs a
representative set of calls through the public wrappers: every structure of the SMC family, the
frames, rotor and reference-model kernels, the MOPSO dominance kernels, the Mellinger kernels
and short flights of the fast engine (six-DoF and the Crazyflie firmware structure). Any index
past an array would raise IndexError there. The script first checks that bounds checking is
really on (a kernel given a short row must raise).
"""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = textwrap.dedent(
    """
    import numpy as np
    from aerialftc.controllers import CONTROLLER_NAMES, default_gains
    from aerialftc import frames
    from aerialftc.systems import reference_model as rm, rotors, smc
    from aerialftc.tuning import mopso
    from aerialftc.vehicles import LARGE_AM

    # 1. bounds checking is on: the mixer kernel given rows of 3 speeds must raise
    try:
        rotors._mix_batch(rotors.mixer_matrix(LARGE_AM), np.ones((2, 3)), np.empty((2, 4)))
    except IndexError:
        pass
    else:
        raise SystemExit("bounds checking is not active")

    rng = np.random.default_rng(3)
    e = rng.uniform(-0.5, 0.5, (5, 3))
    frames.rotation_body_to_world(e)
    frames.euler_rates(e, rng.normal(size=(5, 3)))
    frames.euler_accelerations(e, rng.normal(size=(5, 3)), rng.normal(size=(5, 3)))
    frames.quaternion_rotation(rng.normal(size=(5, 4)))
    w = rng.uniform(3000, 6000, (5, 4))
    U = rotors.mix(w, LARGE_AM)
    rotors.inverse_mix(U, LARGE_AM, rng.uniform(0.3, 1, (5, 4)))
    rotors.rotor_wrench(w, rng.normal(size=(5, 3)), LARGE_AM)
    x = np.zeros((5, 12)); x[:, 2] = 1.0; x[:, 3:6] = e
    xdot = rm.newton_euler_derivatives(x, w, LARGE_AM, disturbance=rng.normal(size=6))
    rm.reference_state_output(x, xdot)

    vt = smc.VehicleTerms.from_vehicle(LARGE_AM)
    state = np.zeros((5, 21)); state[:, 2] = 1.0; state[:, 3:6] = e
    ref = np.zeros(12); ref[:3] = [0.3, -0.2, 1.5]
    cmd = rng.normal(scale=0.1, size=(5, 6))
    smc.model_terms(vt, state[:, :6], state[:, 6:12])
    for name in CONTROLLER_NAMES:
        g = default_gains(name)
        cs = smc.initial_state(name, g, (5,))
        for _ in range(3):
            _, _, _, cs = smc.smc_update(name, vt, g, state, ref, cs, 0.002)
        smc.smc_update(name, vt, g, state, ref, cs, 0.002, attitude_command=cmd)

    F = rng.random((40, 3)); CV = np.where(rng.random(40) < 0.2, rng.random(40), 0.0)
    mopso.constrained_dominance(F, CV)
    mopso.non_dominated_unique(F, CV, n_front=10)

    from aerialftc.scenario import load_scenario, resolve_gains
    from aerialftc.engine import simulate_population
    from aerialftc.controllers import gains_to_vector
    sc = load_scenario("quad-tuning").replace(duration=0.1)
    v = gains_to_vector(resolve_gains(sc))
    simulate_population(sc, np.tile(v, (3, 1)) * rng.uniform(1.0, 1.2, (3, v.size)))

    # the Crazyflie firmware structure: the Mellinger kernels' wrappers, the controller kernel
    # through its LeafSystem (Drake) and the engine (SMC and Mellinger, the neural FDD, an arm)
    from aerialftc.systems import baselines
    from aerialftc.diagrams.flight import simulate
    from aerialftc import engine
    mg = baselines.MellingerGains.for_vehicle(LARGE_AM)
    baselines.mellinger_update(mg, vt, state, ref, baselines.initial_mellinger_state((5,)), 0.002)
    cf = load_scenario("cf-hover-fault").replace(duration=0.05)
    mel = cf.replace(controller="Mellinger", gains_preset="", gains={})
    for s in (cf, mel):
        simulate(s)
        engine.fly(s)
    engine.fly(load_scenario("cfam-hover-fault").replace(duration=0.05, fdd="nn"))
    # the neural FDD's total-loss detector latching (issue 28), then its held state
    from aerialftc.systems.rotors import RotorFault
    lost = (RotorFault(rotor=1, kind="total", t=0.02),)
    log = engine.fly(load_scenario("am-hover-fault").replace(duration=0.1, fdd="nn", faults=lost))
    assert log.signals["effectiveness_estimate"][-1, 0] == 1e-3, "not latched"
    print("ok")
    """
)


@pytest.mark.slow
def test_kernels_under_numba_boundscheck(tmp_path):
    env = dict(os.environ, NUMBA_BOUNDSCHECK="1", NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    run = subprocess.run(
        [sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=900
    )
    assert run.returncode == 0 and run.stdout.strip().endswith("ok"), run.stderr[-3000:]
