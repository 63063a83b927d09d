"""``aerialftc fdd generate|train|eval``: the neural-FDD commands (wired by aerialftc.cli).

::

    aerialftc fdd generate --out train.npz [--scenario sample-mission] [--flights 30]
                           [--fault-free 4] [--seed 1] [--duration 4] [--stride 10]
    aerialftc fdd train --data train.npz --out model.npz [--structure bank]
                        [--network feedforward] [--algorithm br] [--hidden 10] [--epochs 60]
    aerialftc fdd eval --out DIR [--train train.npz --test test.npz]
    aerialftc fdd ship CRAZYFLIE|CRAZYFLIE_AM [--out model.npz] [--data-out data.npz]
    aerialftc fdd ship-detector LARGE_AM [--out model.npz]
    aerialftc fdd evaluate-detector LARGE_AM --out DIR [--model model.npz] [--flights N]
                                    [--long-flights N] [--seed N]

``train`` and ``eval`` need PyTorch (``pip install 'aerialftc[train]'``); without it they say
so in one line (exit 2) and ``generate`` still works.

``ship`` rebuilds a shipped Crazyflie model from its recipe (:mod:`aerialftc.fdd.ship`): flies
the training flights in the firmware structure, trains, and writes the model to the package's
``fdd/models/`` (or ``--out``).

``ship-detector`` retrains the total-loss detector of a shipped model from its recipe
(:mod:`aerialftc.fdd.detector`, :data:`aerialftc.fdd.ship.DETECTOR_RECIPES`) and writes it
beside the model's estimator nets, which it leaves as they are. ``evaluate-detector`` flies the
recipe's held-out flights with the detector in the loop and prints its detection latency,
missed detections and false alarms per flight-hour (DIR/detector_eval.csv, one row a flight;
DIR/detector_eval.json, the figures).

``eval`` without datasets generates small ones (training seed 1, held-out seed 2), prints the
comparison table, writes DIR/fdd_eval.csv (and the datasets it generated).
"""

from __future__ import annotations

import time
from pathlib import Path


def _usage(err) -> Exception:
    from aerialftc.errors import UsageError

    return UsageError(str(err).splitlines()[0])


def _hidden(text: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(h) for h in text.split(",") if h.strip())
    except ValueError:
        raise _usage(f"--hidden must be comma-separated positive integers, got {text!r}") from None
    if not sizes or any(h < 1 for h in sizes):
        raise _usage(f"--hidden must be comma-separated positive integers, got {text!r}")
    return sizes


def _choices(text: str, allowed, flag) -> tuple[str, ...]:
    items = tuple(s.strip() for s in text.split(",") if s.strip())
    bad = [s for s in items if s not in allowed]
    if not items or bad:
        raise _usage(f"{flag} must be a comma-separated subset of {', '.join(allowed)}")
    return items


def add_fdd_parser(subparsers) -> None:
    """Declare ``fdd generate|train|eval`` on the top-level ``subparsers``."""
    from aerialftc.fdd import KINDS, STRUCTURES

    fdd = subparsers.add_parser("fdd", help="neural-network FDD: generate data, train, evaluate")
    sub = fdd.add_subparsers(dest="fdd_command", required=True, parser_class=type(fdd))

    def data_args(p, flights, fault_free, seed):
        p.add_argument("--scenario", default="sample-mission", help="base scenario (vehicle)")
        p.add_argument("--flights", type=int, default=flights, help="number of flights")
        p.add_argument("--fault-free", type=int, default=fault_free, help="of them, no fault")
        p.add_argument("--seed", type=int, default=seed)
        p.add_argument("--duration", type=float, default=4.0, help="s per flight")
        p.add_argument("--stride", type=int, default=10, help="keep every N-th control step")
        p.add_argument("--max-loss", type=float, default=0.3, help="largest rotor loss drawn")
        p.add_argument("--controllers", default="ISMC_h,AISMC_ph,AISMC_rh")

    gen = sub.add_parser("generate", help="fly random faulty flights and save a dataset")
    data_args(gen, 30, 4, 1)
    gen.add_argument("--out", required=True, help="dataset file (.npz)")

    def train_args(p):
        p.add_argument("--hidden", default="10", help="hidden layer sizes, e.g. 10 or 20,20")
        p.add_argument("--sysid-hidden", default="10", help="two_net identification net sizes")
        p.add_argument("--epochs", type=int, default=60)
        p.add_argument("--train-seed", type=int, default=0)
        p.add_argument("--alpha", type=float, default=0.02, help="EMA weight per control step")

    tr = sub.add_parser("train", help="train one FDD structure and save its model")
    tr.add_argument("--data", required=True, help="dataset from 'fdd generate'")
    tr.add_argument("--structure", choices=STRUCTURES, default="bank")
    tr.add_argument("--network", choices=KINDS, default="feedforward")
    tr.add_argument("--algorithm", choices=("lm", "br", "adam"), default="br")
    tr.add_argument("--test", help="held-out dataset to score the model on")
    tr.add_argument("--out", required=True, help="model file (.npz)")
    train_args(tr)

    ev = sub.add_parser("eval", help="compare structures x networks x training algorithms")
    ev.add_argument("--out", required=True, help="output directory")
    ev.add_argument("--train", help="training dataset (default: generate 16 flights, seed 1)")
    ev.add_argument("--test", help="held-out dataset (default: generate 10 flights, seed 2)")
    ev.add_argument("--structures", default=",".join(STRUCTURES))
    ev.add_argument("--networks", default=",".join(KINDS))
    ev.add_argument("--algorithms", default="lm,br")
    ev.add_argument("--save-best", action="store_true", help="write DIR/best_model.npz")
    train_args(ev)
    from aerialftc.fdd.ship import RECIPES

    sh = sub.add_parser("ship", help="rebuild a shipped Crazyflie FDD model from its recipe")
    sh.add_argument("vehicle", choices=tuple(RECIPES), help="vehicle of the model")
    sh.add_argument("--out", help="model file (default: the shipped model in the package)")
    sh.add_argument("--data-out", help="also write the training dataset here (.npz)")
    from aerialftc.fdd.ship import DETECTOR_RECIPES

    sd = sub.add_parser("ship-detector", help="retrain a shipped model's total-loss detector")
    sd.add_argument("vehicle", choices=tuple(DETECTOR_RECIPES), help="vehicle of the model")
    sd.add_argument("--out", help="model file (default: the shipped model in the package)")
    ed = sub.add_parser("evaluate-detector",
                        help="fly held-out flights with a total-loss detector and score it")
    ed.add_argument("vehicle", choices=tuple(DETECTOR_RECIPES), help="vehicle of the model")
    ed.add_argument("--model", help="model file (default: the vehicle's shipped model)")
    ed.add_argument("--out", required=True, help="output directory")
    ed.add_argument("--flights", type=int, help="random held-out flights (default: recipe's)")
    ed.add_argument("--long-flights", type=int, help="held-out long missions (recipe's)")
    ed.add_argument("--seed", type=int, help="held-out flights' seed (default: the recipe's)")
    fdd.set_defaults(func=cmd_fdd)


def _base(args):
    from aerialftc.scenario import load_scenario

    try:
        return load_scenario(args.scenario)
    except ValueError as err:
        raise _usage(err) from None


def _generate(args, *, flights, fault_free, seed, base=None):
    from aerialftc.fdd.generate import generate_dataset

    controllers = tuple(c.strip() for c in args.controllers.split(",") if c.strip())
    try:
        return generate_dataset(
            base or _base(args),
            flights,
            seed=seed,
            duration=args.duration,
            stride=args.stride,
            controllers=controllers,
            fault_free=fault_free,
            max_loss=args.max_loss,
            progress=True,
        )
    except ValueError as err:
        raise _usage(err) from None


def _config(args):
    from aerialftc.fdd.evaluate import TrainConfig

    try:
        return TrainConfig(
            hidden=_hidden(args.hidden),
            sysid_hidden=_hidden(args.sysid_hidden),
            epochs=args.epochs,
            seed=args.train_seed,
            alpha=args.alpha,
        )
    except ValueError as err:
        raise _usage(err) from None


def _load_data(path):
    from aerialftc.fdd.data import FddDataset

    try:
        return FddDataset.load(path)
    except ValueError as err:
        raise _usage(err) from None


def cmd_fdd(args) -> int:
    """Run ``aerialftc fdd ...``; UsageError (exit 2) for bad arguments or files."""
    from aerialftc.fdd import require_torch
    from aerialftc.outputs import check_out_dir, check_out_file

    cmd = args.fdd_command
    try:  # before anything is flown, trained or written
        if cmd in ("eval", "evaluate-detector"):
            check_out_dir(args.out)
        elif cmd in ("ship", "ship-detector"):
            from aerialftc.fdd.system import shipped_model_path

            check_out_file(args.out or shipped_model_path(args.vehicle))
            if getattr(args, "data_out", None):
                check_out_file(args.data_out, "--data-out")
        else:
            check_out_file(args.out)
    except ValueError as err:
        raise _usage(err) from None
    if cmd == "evaluate-detector":
        return _evaluate_detector(args)
    if cmd == "generate":
        data = _generate(args, flights=args.flights, fault_free=args.fault_free, seed=args.seed)
        data.save(args.out)
        print(f"{data.n_flights} flights, {len(data.X)} samples of {data.X.shape[1]} features; "
              f"written to {args.out}")  # fmt: skip
        return 0
    try:  # train and eval train networks: torch is an optional extra
        require_torch(f"'aerialftc fdd {cmd}'")
    except ImportError as err:
        raise _usage(err) from None
    if cmd == "ship":
        from aerialftc.fdd.ship import build_shipped

        t0 = time.perf_counter()
        model, data, path = build_shipped(args.vehicle, args.out, data_out=args.data_out,
                                          progress=True)  # fmt: skip
        print(f"{data.n_flights} flights ({sum(s == 'completed' for s in data.status)} "
              f"completed), {len(data.X)} samples; {model.structure} {model.info['network']} "
              f"{model.info['algorithm']} trained; {time.perf_counter() - t0:.0f} s; "
              f"written to {path}")  # fmt: skip
        return 0
    if cmd == "ship-detector":
        from aerialftc.fdd.ship import build_detector

        t0 = time.perf_counter()
        model, path = build_detector(args.vehicle, args.out, progress=True)
        d = model.detector
        print(f"total-loss detector: {d.info['training_flights']} training flights, "
              f"{d.info['n_samples']} samples, threshold {d.threshold:.3f} (logit), confirm "
              f"{d.confirm}; {time.perf_counter() - t0:.0f} s; written to {path}")  # fmt: skip
        return 0
    from aerialftc.fdd import evaluate as ev

    cfg = _config(args)
    if cmd == "train":
        data = _load_data(args.data)
        test = _load_data(args.test) if args.test else None
        t0 = time.perf_counter()
        try:
            model = ev.train_model(data, args.structure, args.network, args.algorithm, cfg)
            scores = ev.evaluate_model(model, test) if test is not None else None
        except ValueError as err:
            raise _usage(err) from None
        model.save(args.out)
        msg = f"{args.structure} {args.network} {args.algorithm}: trained in "
        msg += f"{time.perf_counter() - t0:.1f} s"
        if scores:
            msg += (f"; held-out rmse {scores['rmse']:.4f}, delay {scores['delay_s']:.3f} s, "
                    f"false alarms {scores['false_alarm_rate']:.2f}")  # fmt: skip
        print(msg + f"; written to {args.out}")
        return 0
    # eval
    from aerialftc.fdd import KINDS, STRUCTURES

    structures = _choices(args.structures, STRUCTURES, "--structures")
    networks = _choices(args.networks, KINDS, "--networks")
    algorithms = _choices(args.algorithms, ("lm", "br", "adam"), "--algorithms")
    from aerialftc.errors import UsageError
    from aerialftc.outputs import staged_dir

    out = Path(args.out)
    train_data = _load_data(args.train) if args.train else None  # bad files named first
    test_data = _load_data(args.test) if args.test else None
    # written whole into out at the end; a rejection found late leaves nothing behind
    with staged_dir(out, discard=(UsageError,)) as tmp:
        if train_data is None:
            train_data = _generate(_DefaultData(), flights=16, fault_free=3, seed=1)
            train_data.save(tmp / "train.npz")
        if test_data is None:
            test_data = _generate(_DefaultData(), flights=10, fault_free=4, seed=2)
            test_data.save(tmp / "test.npz")
        try:
            rows, models = ev.compare(train_data, test_data, structures=structures,
                                      networks=networks, algorithms=algorithms, config=cfg,
                                      progress=True)  # fmt: skip
        except ValueError as err:
            raise _usage(err) from None
        print(ev.format_table(rows))
        ev.write_csv(rows, tmp / "fdd_eval.csv")
        best = ev.best_row(rows)
        if args.save_best:
            key = (best["structure"], best["network"], best["training"])
            models[key].save(tmp / "best_model.npz")
    print(f"best (lowest rmse): {best['structure']} {best['network']} {best['training']}; "
          f"written to {out / 'fdd_eval.csv'}")  # fmt: skip
    return 0


def _evaluate_detector(args) -> int:
    """``fdd evaluate-detector``: held-out flights, the figures, DIR/detector_eval.csv|json."""
    from aerialftc.fdd.detector import evaluate_detector, format_summary, write_evaluation
    from aerialftc.fdd.ship import detector_recipe
    from aerialftc.fdd.system import load_model

    for flag, n in (("--flights", args.flights), ("--long-flights", args.long_flights),
                    ("--seed", args.seed)):  # fmt: skip
        if n is not None and n < 0:
            raise _usage(f"{flag} must be >= 0, got {n}")
    r = detector_recipe(args.vehicle)
    try:
        if args.model:
            load_model(args.model, expected_vehicle=args.vehicle)
        t0 = time.perf_counter()
        rows, summary = evaluate_detector(r, args.model, n_random=args.flights,
                                          n_long=args.long_flights, seed=args.seed,
                                          progress=True)  # fmt: skip
    except ValueError as err:
        raise _usage(err) from None
    print(format_summary(summary))
    out = write_evaluation(rows, summary, args.out)
    print(f"{len(rows)} flights in {time.perf_counter() - t0:.0f} s; written to "
          f"{out / 'detector_eval.csv'} and detector_eval.json")  # fmt: skip
    return 0


class _DefaultData:
    """The data-generation defaults of ``fdd eval`` (no generate flags there)."""

    scenario = "sample-mission"
    duration = 4.0
    stride = 10
    max_loss = 0.3
    controllers = "ISMC_h,AISMC_ph,AISMC_rh"
