"""The recipes of the shipped Crazyflie FDD models (Ch 7.3.4, 7.4.3), and the one command that
rebuilds them: ``aerialftc fdd ship CRAZYFLIE`` (or ``CRAZYFLIE_AM``).

A recipe fixes everything a model depends on: the base scenario (the Crazyflie firmware
structure of Fig 7.3, whose faults scale a rotor's desired PWM), the flights (number, seed,
length, the controllers drawn, the largest PWM loss, the manoeuvre sizes), the stride, and the
network and training. :func:`build_shipped` generates the flights
(:func:`aerialftc.fdd.generate.generate_dataset`), trains the model
(:func:`aerialftc.fdd.evaluate.train_model`) and writes it to the vehicle's shipped path
(:func:`aerialftc.fdd.system.shipped_model_path`), so ``fdd = "nn"`` in that structure flies it.

The thesis's choices, kept: one feed-forward net per rotor (the four-network structure of Fig
3.5, which 7.3.4 finds best) with a single hidden layer of 15 neurons for the Crazyflie and of
16 for the Crazyflie AM (Figs 7.23, 7.37), trained by Bayesian regularisation (7.4.3; 7.3.4:
better than Levenberg-Marquardt on average for this structure); the thesis flew one rotor's net
(R2), the bank here covers the four. Departure: the thesis's Crazyflie net was trained by LM
(Fig 7.23). LM here does not rebuild the same model: the flights reproduce to about 1e-12
(floating-point order), and LM's damping and early-stopping decisions turn that into weights
that differ by up to 0.1 in the estimate (same held-out rmse within 2 %); BR's weights agree to
about 1e-10, so the shipped model is what the command gives. Ours: the flights (the thesis
does not list its data), short and few enough that the data is flown in a few minutes on 2
cores; manoeuvres smaller than the six-DoF data's (ΔX, ΔY of the
LARGE_AM's ±0.8 m in about 2 s diverge with the Table 7.3 gains), and PWM losses up to 30 %
(CRAZYFLIE, hovering at 62 % of the PWM range) and 10 % (CRAZYFLIE_AM, at 86 %: a larger loss
cannot be made good even in principle; with the firmware's own thrust path — no clip before the
power distribution, each motor clipped, release 2022.09 — an 11 % loss of R4 already diverged
under AISMC_r, so the recipe's 12 % became 10 %, and every recipe flight completes).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class ShipRecipe:
    """How one shipped model is made (module docstring)."""

    vehicle: str
    scenario: str
    flights: int
    fault_free: int
    seed: int
    duration: float
    stride: int
    controllers: tuple[str, ...]
    max_loss: float
    moves: tuple[float, float, float]
    structure: str = "bank"
    network: str = "feedforward"
    algorithm: str = "br"
    hidden: tuple[int, ...] = (10,)
    epochs: int = 60

    def command(self) -> str:
        return f"aerialftc fdd ship {self.vehicle}"


RECIPES = {
    "CRAZYFLIE": ShipRecipe(
        vehicle="CRAZYFLIE",
        scenario="cf-hover-fault",
        flights=24,
        fault_free=4,
        seed=17,
        duration=4.0,
        stride=5,
        controllers=("ISMC", "AISMC_p", "AISMC_r", "Mellinger"),
        max_loss=0.3,
        moves=(0.3, 0.15, 0.3),
        hidden=(15,),
    ),
    "CRAZYFLIE_AM": ShipRecipe(
        vehicle="CRAZYFLIE_AM",
        scenario="cfam-hover-fault",
        flights=24,
        fault_free=4,
        seed=18,
        duration=4.0,
        stride=5,
        controllers=("AISMC_p", "AISMC_r", "Mellinger"),
        max_loss=0.10,
        moves=(0.3, 0.15, 0.3),
        algorithm="br",
        hidden=(16,),
    ),
}


@dataclass(frozen=True)
class DetectorRecipe:
    """How a shipped total-loss detector is made (:mod:`aerialftc.fdd.detector`): the flights
    (``flights`` random ones from ``scenario`` of ``duration`` s with the ``controllers`` and
    ``moves``, ``long_flights`` of ``long_scenario``, drawn from ``seed``; partial losses up to
    ``partial_max``), the net (``hidden``, Adam at ``lr`` for ``epochs`` in batches of
    ``batch``, seeded by ``train_seed``), the rule (``confirm`` updates, the threshold
    ``margin`` logits above the training negatives' peak: 5, chosen on validation flights of
    seeds 34 (CRAZYFLIE) and 36 (CRAZYFLIE_AM), neither a training nor a test seed — the first
    margin, 2, gave false alarms on the Crazyflies' held-out flights) and the held-out flights
    (``test_seed``, ``test_flights``, ``test_long_flights``; the named ones on
    ``hover_scenario`` and ``long_scenario`` at ``long_onset``)."""

    vehicle: str
    scenario: str
    long_scenario: str
    hover_scenario: str
    seed: int
    flights: int
    long_flights: int
    test_seed: int
    test_flights: int
    test_long_flights: int
    duration: float = 4.0
    controllers: tuple[str, ...] = ("ISMC_h", "AISMC_ph", "AISMC_rh")
    moves: tuple[float, float, float] = (0.8, 0.3, 0.6)
    partial_max: float = 0.30
    long_onset: float = 150.0
    beyond_losses: tuple[float, ...] = (0.4, 0.5, 0.7, 0.9)
    severe_losses: tuple[float, ...] = ()  # (lo, hi): partial losses the detector reports lost
    hidden: tuple[int, ...] = (16,)
    lr: float = 0.01
    epochs: int = 30
    batch: int = 1024
    train_seed: int = 0
    confirm: int = 5
    margin: float = 5.0

    def command(self) -> str:
        return f"aerialftc fdd ship-detector {self.vehicle}"

    def to_dict(self) -> dict:
        from dataclasses import asdict

        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


DETECTOR_RECIPES = {
    "LARGE_AM": DetectorRecipe(
        vehicle="LARGE_AM",
        scenario="am-hover-fault",
        long_scenario="farm-coverage",
        hover_scenario="am-hover-fault",
        seed=28,
        flights=240,
        long_flights=8,
        test_seed=29,
        test_flights=200,
        test_long_flights=20,
        severe_losses=(0.34, 0.95),
    ),
    # the Crazyflie firmware structure (Fig 7.3): the recipes' controllers and manoeuvres of
    # RECIPES; partial losses of the desired PWM up to 35 % (CRAZYFLIE: the PWM-level yaw-held
    # limit is 37.5 %) and 10 % (CRAZYFLIE_AM: 13.2 % for R1, R4; 15.3 % for R2, R3; an 11 %
    # loss of R4 already diverges under AISMC_r); the "long" flights: the whole 30 s hover
    "CRAZYFLIE": DetectorRecipe(
        vehicle="CRAZYFLIE",
        scenario="cf-hover-fault",
        long_scenario="cf-hover-fault",
        hover_scenario="cf-hover-fault",
        seed=30,
        flights=240,
        long_flights=20,
        test_seed=31,
        test_flights=200,
        test_long_flights=60,
        long_onset=20.0,
        controllers=("ISMC", "AISMC_p", "AISMC_r", "Mellinger"),
        moves=(0.3, 0.15, 0.3),
        partial_max=0.35,
        beyond_losses=(0.45, 0.6, 0.8),
    ),
    "CRAZYFLIE_AM": DetectorRecipe(
        vehicle="CRAZYFLIE_AM",
        scenario="cfam-hover-fault",
        long_scenario="cfam-hover-fault",
        hover_scenario="cfam-hover-fault",
        seed=32,
        flights=240,
        long_flights=20,
        test_seed=33,
        test_flights=200,
        test_long_flights=60,
        long_onset=20.0,
        controllers=("AISMC_p", "AISMC_r", "Mellinger"),
        moves=(0.3, 0.15, 0.3),
        partial_max=0.10,
        beyond_losses=(0.2, 0.4, 0.7),
    ),
}


def detector_recipe(vehicle: str) -> DetectorRecipe:
    """The detector recipe of ``vehicle``; one-line ValueError for another vehicle."""
    if vehicle not in DETECTOR_RECIPES:
        raise ValueError(f"no total-loss detector recipe for {vehicle!r}; recipes: "
                         f"{', '.join(DETECTOR_RECIPES)}")  # fmt: skip
    return DETECTOR_RECIPES[vehicle]


def build_detector(vehicle: str, out=None, *, estimator=None, progress: bool = False):
    """Train ``vehicle``'s total-loss detector from its recipe and write the shipped model
    (or ``out``) with it beside the estimator's nets, which are kept as they are (read from
    ``estimator``, default the shipped model; its flights fly them). Returns
    ``(model, path)``. Needs PyTorch."""
    from dataclasses import replace

    from aerialftc.fdd.detector import train_detector
    from aerialftc.fdd.system import load_model, shipped_model_path

    r = detector_recipe(vehicle)
    shipped = shipped_model_path(vehicle) if estimator is None else Path(estimator)
    det, _ = train_detector(r, progress=progress, model_path=shipped)
    model = replace(load_model(shipped), detector=det)
    path = Path(out) if out is not None else shipped
    model.save(path)
    return model, path


def recipe(vehicle: str) -> ShipRecipe:
    """The recipe of ``vehicle``'s shipped model; one-line ValueError for another vehicle."""
    if vehicle not in RECIPES:
        raise ValueError(f"no shipped-model recipe for {vehicle!r}; recipes: "
                         f"{', '.join(RECIPES)}")  # fmt: skip
    return RECIPES[vehicle]


def generate_recipe_data(r: ShipRecipe, *, progress: bool = False):
    """The recipe's training flights, flown (an :class:`~aerialftc.fdd.data.FddDataset`)."""
    from aerialftc.fdd.generate import generate_dataset
    from aerialftc.scenario import load_scenario

    base = load_scenario(r.scenario)
    if base.vehicle.name != r.vehicle:
        raise ValueError(f"recipe scenario {r.scenario} flies {base.vehicle.name}, not {r.vehicle}")
    return generate_dataset(base, r.flights, seed=r.seed, duration=r.duration, stride=r.stride,
                            controllers=r.controllers, fault_free=r.fault_free,
                            max_loss=r.max_loss, progress=progress, moves=r.moves)  # fmt: skip


def train_recipe(r: ShipRecipe, data):
    """The recipe's model trained on ``data`` (needs PyTorch), its provenance in ``info``."""
    from dataclasses import replace

    from aerialftc.fdd.evaluate import TrainConfig, train_model

    model = train_model(data, r.structure, r.network, r.algorithm,
                        TrainConfig(hidden=r.hidden, epochs=r.epochs))  # fmt: skip
    info = {**model.info, "command": r.command(), "scenario": r.scenario,
            "data_seed": r.seed, "flights": r.flights, "stride": r.stride,
            "controllers": list(r.controllers), "max_loss": r.max_loss,
            "moves": list(r.moves), "statuses": list(data.status)}  # fmt: skip
    return replace(model, info=info)


def build_shipped(vehicle: str, out=None, *, data_out=None, progress: bool = False):
    """Generate, train and write ``vehicle``'s model (default: its shipped path). Returns
    ``(model, data, path)``."""
    from aerialftc.fdd.system import shipped_model_path

    r = recipe(vehicle)
    data = generate_recipe_data(r, progress=progress)
    if data_out is not None:
        data.save(data_out)
    model = train_recipe(r, data)
    path = Path(out) if out is not None else shipped_model_path(vehicle)
    model.save(path)
    if vehicle in DETECTOR_RECIPES:  # its detector flies with the new estimator: rebuilt too
        model, _ = build_detector(vehicle, path, estimator=path, progress=progress)
    return model, data, path


__all__ = ["DETECTOR_RECIPES", "RECIPES", "DetectorRecipe", "ShipRecipe", "build_detector",
           "build_shipped", "detector_recipe", "generate_recipe_data", "recipe",
           "train_recipe"]  # fmt: skip
