"""The neural FDD in the fast engine against the diagram's NeuralFdd block (Ch 3.2.3).

The engine runs the shipped LARGE_AM model (a bank of four 18-10-1 nets, merged) through the
kernel :func:`aerialftc.fdd.inference.dense_forward_into` — the same kernel the block's
``NumpyNet.forward`` calls for one sample — on the features of the measured thesis state of
the stepped plant (the step's acceleration (v_{n+1} − v_n)/h, as the discrete MultibodyPlant
reports it), the previous commanded U and the arm, with the same EMA and clipping, updated at
the control instants; the mixer divides by the held estimate. Both engines then fly the same
flight: the estimate to 1e-12, every signal to 1e-9 of its largest value.
"""

from __future__ import annotations

import tomllib

import numpy as np

from aerialftc import engine
from aerialftc.diagrams.flight import simulate
from aerialftc.fdd.system import load_model, shipped_model_path
from aerialftc.scenario import scenario_from_mapping
from aerialftc.scenarios import __file__ as _scenarios_init
from aerialftc.vehicles import LARGE_AM


def _sample_mission_nn():
    """sample-mission cut to 3 s: an arm cycle from 0.5 s, rotor 3 at 80 % from 1 s, active FTC
    with the shipped neural FDD."""
    with open(_scenarios_init.replace("__init__.py", "sample-mission.toml"), "rb") as f:
        data = tomllib.load(f)
    data["duration"] = 3.0
    data["mission"]["arm_cycles"] = [[0.5, 2.0]]
    data["mission"]["waypoints"] = [[0.0, 0.0, 0.0, 0.0, 0.0], [3.0, 0.2, 0.0, 1.0, 0.0]]
    data["faults"] = [{"rotor": 3, "loss": 0.2, "t": 1.0}]
    data["fdd"] = {"mode": "nn"}
    return scenario_from_mapping(data)


def test_dense_kernel_is_the_bank_of_nets():
    """The merged bank through the kernel equals the four nets' own batched forward (1e-12)."""
    model = load_model(shipped_model_path(LARGE_AM))
    rng = np.random.default_rng(2)
    X = rng.normal(size=(20, model.n_features))
    want = np.concatenate([model.nets[r]._forward_batch(X) for r in ("r1", "r2", "r3", "r4")],
                          axis=1)  # fmt: skip
    got = np.array([model.single_net().forward(x) for x in X])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_neural_fdd_flight_agrees_with_the_diagram():
    s = _sample_mission_nn()
    lf, ld = engine.fly(s), simulate(s)
    assert lf.status == ld.status == "completed"
    assert set(lf.signals) == set(ld.signals) - {"controller_state"}
    est_f, est_d = lf.signals["effectiveness_estimate"], ld.signals["effectiveness_estimate"]
    np.testing.assert_allclose(est_f, est_d, rtol=0, atol=1e-12)
    for name, got in lf.signals.items():
        want = ld.signals[name]
        if name == "state":  # the accelerations differ by one step (documented in engine.fly)
            got, want = got[:, np.r_[0:12, 18:21]], want[:, np.r_[0:12, 18:21]]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * max(np.abs(want).max(), 1.0),
                                   err_msg=name)  # fmt: skip
    assert abs(est_f[-1, 2] - 0.8) < 0.05  # it does see rotor 3's loss


def _two_net_model(vehicle, structure="six_dof", seed=0):
    """A two_net FDD (Fig 3.3) built from seeded small weights (no training: what is checked is
    that both engines compute the same thing): the sysid net estimates the accelerations from
    the other features, the fault net maps residuals and U to estimates near 0.95."""
    from aerialftc.fdd.data import feature_names
    from aerialftc.fdd.inference import NumpyNet
    from aerialftc.fdd.spec import NetworkSpec
    from aerialftc.fdd.system import FddModel

    rng = np.random.default_rng(seed)
    names = feature_names(vehicle)

    def net(n_in, n_out, y_base):
        spec = NetworkSpec("feedforward", n_in, (5,), n_out)
        weights = (0.3 * rng.normal(size=(5, n_in)), 0.05 * rng.normal(size=(n_out, 5)))
        return NumpyNet(spec, weights, (0.1 * rng.normal(size=5), 0.01 * rng.normal(size=n_out)),
                        np.zeros(n_in), np.full(n_in, 0.05), np.full(n_out, y_base - 1.0),
                        np.ones(n_out), vehicle=vehicle.name)  # fmt: skip

    nets = {"sysid": net(len(names) - 4, 4, 0.0), "fault": net(8, 4, 0.95)}
    return FddModel("two_net", nets, vehicle.name, names, alpha=0.05,
                    info={"structure": structure} if structure != "six_dof" else {})


def test_two_net_kernel_is_the_two_nets():
    """One sample through :func:`two_net_forward_into` (what the block and the engine call)
    equals the two nets' batched numpy forward on the residuals (1e-12)."""
    model = _two_net_model(LARGE_AM)
    X = np.random.default_rng(4).normal(size=(20, model.n_features))
    want = model.raw_estimate(X)  # batched: the numpy path
    got = np.array([model.raw_estimate(x) for x in X])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_two_net_flight_agrees_with_the_diagram(tmp_path):
    path = _two_net_model(LARGE_AM).save(tmp_path / "two_net.npz")
    s = _sample_mission_nn().replace(fdd_model=str(path))
    lf, ld = engine.fly(s), simulate(s)
    assert lf.status == ld.status == "completed"
    est_f, est_d = lf.signals["effectiveness_estimate"], ld.signals["effectiveness_estimate"]
    np.testing.assert_allclose(est_f, est_d, rtol=0, atol=1e-12)
    assert est_f[-1].min() < 0.99 and np.ptp(est_f, axis=0).max() > 1e-3  # the net's, moving
    for name, got in lf.signals.items():
        want = ld.signals[name]
        if name == "state":
            got, want = got[:, np.r_[0:12, 18:21]], want[:, np.r_[0:12, 18:21]]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * max(np.abs(want).max(), 1.0),
                                   err_msg=name)  # fmt: skip
