"""Real-time factor of the Drake FTC diagram, its cost per block per step, and the bare-plant floor.

For each scenario (default: ``farm-coverage``, ``sample-mission`` and ``quad-tuning``, their full
durations) this reports, all measured in one process one after the other:

* the real-time factor of ``simulate(make_ftc_diagram(scenario))`` (simulated s per wall s,
  the flight loop only, after a short warm-up flight that compiles and caches the kernels), and
  the CPU real-time factor (simulated s per CPU s of the whole ``simulate`` call, the record's
  extraction and derived signals included): on a loaded machine the CPU figures move less;
* the floor: the bare MultibodyPlant of the same vehicle (``build_multibody``), the same
  discrete time step, constant hover inputs from C++ sources, no Python block, alone and with as
  many C++ log sinks at the control rate as the diagram's logging publishes; and the ratio of the
  diagram's real-time factor to the bare floor (the number that load on the machine moves least);
* issue 27's floor, "floor off": the bare LARGE_AM MultibodyPlant, 1 ms step, sampled output
  ports off (the library's plant since issue 27), zero forces, measured right after the flight,
  and each flight's real-time factor as a ratio to it ("RTF/off", goals in ``GOALS_OFF``);
* the cost of every Python callback (output calc, discrete update, publish, the simulator
  monitor) in µs per plant step, exclusive of the callbacks it evaluates in turn, from a second,
  instrumented flight (each callback wrapped in a timer at declaration; the wrapper adds about
  0.3 µs per call, so these run slightly high). "C++ and framework" is the rest of the wall time.

``--bound`` also flies each scenario's *structure bound*: the same diagram (the same leaf systems,
ports, prerequisites, event rates and log) with every Python callback replaced, in a separate
process, by one that does no work: ``noop`` (outputs written as zeros, updates leave the state as
it is) and ``reads`` (each callback also evaluates every connected input port of its system, as
any real block must, then writes zeros). The monitor never stops these flights (the vehicle, with
zero rotor force, falls freely; the plant has no contact, so its step costs the same). Their
real-time factors are what pydrake's Python LeafSystems and Drake's framework allow this
structure with none of the library's arithmetic: an upper bound on any implementation that keeps
every Python component its own LeafSystem at these rates. ``--bound-duration`` caps their
flights (default 20 s). ``--bound`` also measures, once, pydrake's cost of a leaf that only
exists (:func:`leaf_tax`: the witness-function query the simulator makes after every update,
per Python and per C++ leaf, and a bare plant's step beside 20 empty leaves of each kind).

``--baseline REF`` also measures the library as it was at git ref REF (``git archive`` into a
temporary directory, run in a subprocess with that directory on ``PYTHONPATH``), one after the
other in the same invocation, and prints the two side by side: the before/after table.

Run::

    python benchmarks/flight_speed.py                          # after only, full flights
    python benchmarks/flight_speed.py --baseline 956d06f       # before and after issue 14's
                                                               # fourth round (~4 min, 2 cores)
    python benchmarks/flight_speed.py --duration 20 sample-mission --baseline main
    python benchmarks/flight_speed.py --profile farm-coverage --duration 10   # cProfile top 25
    python benchmarks/flight_speed.py --bound --duration 60    # with the structure bound

``--unsampled`` also measures this checkout with ``add_plant(sampled_output_ports=False)`` in every
diagram (version "unsampled", after "after", with its own floors): the plant steps by a discrete
update, the witness query runs once per ``AdvanceTo``, and the control-rate blocks read the
state one plant step earlier than the flights do (other numbers): what that structure would
give.

``--cpp-plant-path`` also measures this checkout with the plant-rate path off Python
(:mod:`cpp_plant_path`, version "cpp-plant-path": the plant unsampled, the rotor wrench from
Drake's C++ ``SymbolicVectorSystem`` and ``Propeller`` without the gyroscopic term and the
disturbance input, no simulator monitor; other flights): what the issue's aim, no Python
callback on the 1 ms step with the control-rate blocks as they are, would give. With
``--bound`` its structure bounds are flown too.

``--duration`` caps every flight (the real-time factor of a flight is roughly stationary; the
goals of issue 14 are for the full flights). ``--blocks-duration`` caps the instrumented flight.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DEFAULT_SCENARIOS = ("farm-coverage", "sample-mission", "quad-tuning")
GOALS = {"farm-coverage": 20.0, "sample-mission": 25.0, "quad-tuning": 30.0}  # issue 14
GOALS_OFF = {"farm-coverage": 0.30, "sample-mission": 0.35, "quad-tuning": 0.40}  # issue 27
REPO = Path(__file__).resolve().parents[1]


# -- instrumentation of Python callbacks ---------------------------------------------------------

_CALLBACK_DECLS = (
    "DeclareVectorOutputPort",
    "DeclareAbstractOutputPort",
    "DeclarePeriodicDiscreteUpdateEvent",
    "DeclarePeriodicPublishEvent",
    "DeclarePeriodicUnrestrictedUpdateEvent",
    "DeclarePerStepDiscreteUpdateEvent",
    "DeclarePerStepPublishEvent",
    "DeclarePerStepUnrestrictedUpdateEvent",
    "DeclareForcedPublishEvent",
    "DeclareForcedDiscreteUpdateEvent",
    "DeclareInitializationDiscreteUpdateEvent",
    "DeclareInitializationPublishEvent",
)


def _with_callback(args, kwargs, replace):
    """The arguments of a ``LeafSystem.Declare*`` call with its callback (the first callable
    positional argument, else the ``calc``, ``update`` or ``publish`` keyword) replaced by
    ``replace(callback)``."""
    args, kwargs = list(args), dict(kwargs)
    for i, a in enumerate(args):
        if callable(a) and not isinstance(a, type):
            args[i] = replace(a)
            return args, kwargs
    for k in ("calc", "update", "publish"):
        if k in kwargs:
            kwargs[k] = replace(kwargs[k])
            break
    return args, kwargs


class CallbackTimer:
    """Wraps every Python callback a LeafSystem declares (and the simulator monitor) in a timer.

    ``install()`` patches pydrake's ``LeafSystem.Declare*`` methods, so only systems built after
    it are timed. Times are exclusive: a callback that evaluates another block's output does not
    count that block's time.
    """

    def __init__(self):
        self.records = {}  # (system or None, label) -> [calls, seconds]
        self._stack = [0.0]
        self._saved = {}

    def _wrap(self, fn, key):
        rec = self.records.setdefault(key, [0, 0.0])
        stack = self._stack
        clock = time.perf_counter

        def timed(*args):
            t0 = clock()
            stack.append(0.0)
            try:
                return fn(*args)
            finally:
                dt = clock() - t0
                rec[0] += 1
                rec[1] += dt - stack.pop()
                stack[-1] += dt

        return timed

    def install(self):
        from pydrake.systems.analysis import Simulator
        from pydrake.systems.framework import LeafSystem

        for decl in _CALLBACK_DECLS:
            orig = getattr(LeafSystem, decl, None)
            if orig is None:
                continue
            self._saved[(LeafSystem, decl)] = orig
            setattr(LeafSystem, decl, self._patched(orig, decl))
        orig_monitor = Simulator.set_monitor
        self._saved[(Simulator, "set_monitor")] = orig_monitor
        timer = self

        def set_monitor(sim, monitor):
            return orig_monitor(sim, timer._wrap(monitor, (None, "simulator monitor")))

        Simulator.set_monitor = set_monitor

    def uninstall(self):
        for (cls, name), orig in self._saved.items():
            setattr(cls, name, orig)
        self._saved.clear()

    def _patched(self, orig, decl):
        timer = self
        kind = decl.removeprefix("Declare")

        def declare(system, *args, **kwargs):
            label = str(args[0]) if "OutputPort" in decl and args else kind
            if "Periodic" in decl and len(args) >= 2:
                label = f"{kind} every {float(args[0]) * 1e3:g} ms"
            args, kwargs = _with_callback(args, kwargs, lambda f: timer._wrap(f, (system, label)))
            return orig(system, *args, **kwargs)

        return declare

    def table(self, steps: int):
        """Rows (block, callback, calls per step, µs per step, µs per call), costliest first."""
        rows = []
        for (system, label), (calls, secs) in self.records.items():
            if not calls:
                continue
            name = "simulate" if system is None else system.get_name()
            rows.append((name, label, calls / steps, secs / steps * 1e6, secs / calls * 1e6))
        rows.sort(key=lambda r: -r[3])
        return rows


class Skeleton:
    """Replaces every Python callback a LeafSystem declares with one that does no work (see the
    module docstring, ``--bound``), and the simulator monitor with one that never stops the run.
    ``install()`` patches pydrake's ``LeafSystem.Declare*`` methods for the rest of the process.
    """

    def __init__(self, variant: str):
        if variant not in ("noop", "reads"):
            raise ValueError(f"skeleton variant must be noop or reads, got {variant!r}")
        self.variant = variant

    def _callback(self, system, output: bool):
        if self.variant == "noop":
            return (lambda context, out: out.SetZero()) if output else (lambda *args: None)
        ports = []

        def reads(context, *args):
            if not ports:  # the system's inputs, once (the system is built by now)
                ports.extend(system.get_input_port(i) for i in range(system.num_input_ports()))
            for port in ports:
                if port.HasValue(context):
                    port.Eval(context)
            if output:
                args[0].SetZero()

        return reads

    def install(self):
        from pydrake.systems.analysis import Simulator
        from pydrake.systems.framework import EventStatus, LeafSystem

        skeleton = self
        for decl in _CALLBACK_DECLS:
            orig = getattr(LeafSystem, decl, None)
            if orig is None:
                continue

            def declare(system, *args, _orig=orig, _output="OutputPort" in decl, **kwargs):
                args, kwargs = _with_callback(
                    args, kwargs, lambda f: skeleton._callback(system, _output)
                )
                return _orig(system, *args, **kwargs)

            setattr(LeafSystem, decl, declare)
        orig_monitor = Simulator.set_monitor
        nothing = EventStatus.DidNothing()
        Simulator.set_monitor = lambda sim, monitor: orig_monitor(sim, lambda root: nothing)


def leaf_tax(vehicle_name="LARGE_AM", n=20, duration=5.0, calls=20000):
    """pydrake's cost of a LeafSystem that only exists (no ports, no events): µs per call of the
    whole diagram's GetWitnessFunctions per leaf (the simulator asks after every update), for
    ``n`` empty Python leaves and ``n`` C++ ``Gain`` leaves; and µs per plant step of the bare
    MultibodyPlant of ``vehicle_name`` (1 ms step, hover force) alone, beside ``n`` empty Python
    leaves and beside ``n`` C++ ones (:func:`plant_floor`)."""
    from pydrake.systems.framework import DiagramBuilder, LeafSystem
    from pydrake.systems.primitives import Gain

    from aerialftc import vehicles

    class Empty(LeafSystem):
        pass

    def leaves(builder, kind):
        for _ in range(n if kind else 0):
            builder.AddSystem(Empty() if kind == "python" else Gain(1.0, 1))

    out = {}
    for kind in ("python", "c++"):
        b = DiagramBuilder()
        leaves(b, kind)
        d = b.Build()
        ctx = d.CreateDefaultContext()
        t0 = time.perf_counter()
        for _ in range(calls):
            d.GetWitnessFunctions(ctx)
        out[f"witness_us_per_{kind}_leaf"] = (time.perf_counter() - t0) / calls / n * 1e6
    v, step = getattr(vehicles, vehicle_name), 1e-3
    for kind in (None, "python", "c++"):
        rtf = plant_floor(v, step, duration, add=lambda b, kind=kind: leaves(b, kind))[0]
        out[f"plant_us_per_step_{kind or 'alone'}"] = step / rtf * 1e6
    out["n"] = n
    return out


def measure_skeleton(name, variant, duration=20.0):
    """Real-time factor of scenario ``name``'s structure bound (``Skeleton(variant)``), a flight
    of at most ``duration`` s after a short warm-up. Call in a fresh process."""
    from aerialftc.scenario import load_scenario

    Skeleton(variant).install()
    s = load_scenario(name)
    s = s.replace(duration=min(duration, s.duration))
    _fly(s.replace(duration=min(0.2, s.duration)))
    log, _, cpu = _fly(s)
    return {
        "scenario": name,
        "variant": variant,
        "status": log.status,
        "sim_time_s": log.sim_time_s,
        "rtf": log.sim_time_s / log.wall_time_s,
        "cpu_rtf": log.sim_time_s / cpu,
        "us_per_step": log.wall_time_s / max(1, round(log.sim_time_s / s.time_step)) * 1e6,
    }


# -- measurements (run in a worker process, against whatever `aerialftc` it imports) --------------


def _fly(scenario):
    """(log, number of log sinks, CPU seconds of the whole ``simulate`` call: the flight loop
    and the record's extraction and derived signals)."""
    from aerialftc.diagrams.flight import make_ftc_diagram, simulate

    built = make_ftc_diagram(scenario)
    c0 = time.process_time()
    log = simulate(built)
    cpu = time.process_time() - c0
    n_sinks = len(getattr(built, "loggers", {}) or {})
    return log, n_sinks, cpu


def plant_floor(vehicle, time_step, duration, n_sinks=0, sink_period=0.002, add=None,
                sampled=True, hover=True):  # fmt: skip
    """Real-time factor of the bare MultibodyPlant of ``vehicle``: hover generalized force
    (zero with ``hover=False``) and zero arm torques from C++ constant sources, ``n_sinks`` C++
    VectorLogSinks on its state, and whatever ``add(builder)`` adds beside it; ``sampled`` the
    plant's ``use_sampled_output_ports`` (True: Drake's default, the floor of issue 14; False:
    the library's plant since issue 27, a step by a discrete update). Returns (wall, CPU)
    real-time factors."""
    import numpy as np
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

    from aerialftc.systems.plant import build_multibody, set_plant_state

    b = DiagramBuilder()
    config = MultibodyPlantConfig(time_step=time_step, use_sampled_output_ports=sampled)
    plant, scene_graph = AddMultibodyPlant(config, b)
    layout = build_multibody(plant, vehicle, scene_graph)
    force = np.zeros(layout.nv)
    force[5] = vehicle.mass * 9.81 if hover else 0.0  # world-z force on the floating joint
    src = b.AddSystem(ConstantVectorSource(force))
    b.Connect(src.get_output_port(), plant.get_applied_generalized_force_input_port())
    if layout.n_arm:
        zero = b.AddSystem(ConstantVectorSource(np.zeros(layout.n_arm)))
        b.Connect(zero.get_output_port(), plant.get_actuation_input_port())
    for _ in range(n_sinks):
        sink = b.AddSystem(VectorLogSink(layout.nx, sink_period))
        b.Connect(plant.get_state_output_port(), sink.get_input_port())
    if add is not None:
        add(b)
    diagram = b.Build()
    sim = Simulator(diagram)
    ctx = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    set_plant_state(plant, ctx, vehicle, [0.0, 0.0, 2.0])
    sim.Initialize()
    t0, c0 = time.perf_counter(), time.process_time()
    sim.AdvanceTo(duration)
    return duration / (time.perf_counter() - t0), duration / (time.process_time() - c0)


def measure(name, duration=None, blocks_duration=None):
    """All numbers for one scenario in this process (see the module docstring)."""
    from aerialftc import vehicles
    from aerialftc.scenario import load_scenario

    s = load_scenario(name)
    if duration:
        s = s.replace(duration=min(duration, s.duration))
    _fly(s.replace(duration=min(0.2, s.duration)))  # warm-up: kernels compiled, caches loaded
    t0 = time.perf_counter()
    log, n_sinks, cpu = _fly(s)
    total_wall = time.perf_counter() - t0
    out = {
        "scenario": name,
        "status": log.status,
        "sim_time_s": log.sim_time_s,
        "flight_wall_s": log.wall_time_s,
        "build_and_flight_wall_s": total_wall,
        "rtf": log.sim_time_s / log.wall_time_s,
        "cpu_rtf": log.sim_time_s / cpu,
        "time_step": s.time_step,
        "control_period": s.control_period,
        "n_sinks": n_sinks,
    }
    out["floor_rtf"], out["floor_cpu_rtf"] = plant_floor(s.vehicle, s.time_step, s.duration)
    out["floor_sinks_rtf"] = plant_floor(
        s.vehicle, s.time_step, s.duration, n_sinks, s.control_period
    )[0]
    out["ratio_to_floor"] = out["rtf"] / out["floor_rtf"]
    out["cpu_ratio_to_floor"] = out["cpu_rtf"] / out["floor_cpu_rtf"]
    # issue 27's floor: the bare LARGE_AM plant, 1 ms, sampled output ports off, zero forces
    out["floor_off_rtf"], out["floor_off_cpu_rtf"] = plant_floor(
        vehicles.LARGE_AM, 1e-3, s.duration, sampled=False, hover=False
    )
    out["ratio_to_floor_off"] = out["rtf"] / out["floor_off_rtf"]
    out["cpu_ratio_to_floor_off"] = out["cpu_rtf"] / out["floor_off_cpu_rtf"]
    # instrumented flight: cost per block per step
    bd = min(blocks_duration or s.duration, s.duration)
    sb = s.replace(duration=bd)
    timer = CallbackTimer()
    timer.install()
    try:
        from aerialftc.diagrams.flight import make_ftc_diagram, simulate

        blog = simulate(make_ftc_diagram(sb))
    finally:
        timer.uninstall()
    steps = max(1, round(blog.sim_time_s / s.time_step))
    rows = timer.table(steps)
    python_us = sum(r[3] for r in rows)
    out["blocks"] = rows
    out["blocks_sim_time_s"] = blog.sim_time_s
    out["blocks_wall_us_per_step"] = blog.wall_time_s / steps * 1e6
    out["python_us_per_step"] = python_us
    return out


def worker(args):
    if args.worker_cpp_plant_path:  # the plant-rate path in C++ (issue 27's second attempt)
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import cpp_plant_path

        cpp_plant_path.install()
    if args.worker_unsampled:  # every diagram's plant without sampled output ports
        from aerialftc.systems import plant

        plant.add_plant.__kwdefaults__["sampled_output_ports"] = False
    if args.skeleton == "tax":
        results = leaf_tax()
    elif args.skeleton:
        results = [measure_skeleton(n, args.skeleton, args.bound_duration) for n in args.scenarios]
    else:
        results = [measure(n, args.duration, args.blocks_duration) for n in args.scenarios]
    Path(args.worker_json).write_text(json.dumps(results))


# -- driver --------------------------------------------------------------------------------------


def _run_worker(pythonpath, scenarios, args, label, skeleton=None, unsampled=False,
                cpp_plant_path=False):  # fmt: skip
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        path = f.name
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker-json", path, *scenarios]
    if skeleton:
        cmd += ["--skeleton", skeleton, "--bound-duration", str(args.bound_duration)]
        label = f"{label}, structure bound '{skeleton}'"
    else:
        if args.duration:
            cmd += ["--duration", str(args.duration)]
        if args.blocks_duration:
            cmd += ["--blocks-duration", str(args.blocks_duration)]
    if unsampled:
        cmd += ["--worker-unsampled"]
    if cpp_plant_path:
        cmd += ["--worker-cpp-plant-path"]
    env = dict(os.environ, PYTHONPATH=str(pythonpath))
    print(f"[{label}] measuring {', '.join(scenarios)} with aerialftc from {pythonpath} ...",
          flush=True)  # fmt: skip
    subprocess.run(cmd, env=env, check=True)
    results = json.loads(Path(path).read_text())
    os.unlink(path)
    return results


def _measure_version(pythonpath, args, label, unsampled=False, cpp_plant_path=False):
    """The measurements of one version; with ``--bound`` its structure bounds merged in."""
    results = _run_worker(pythonpath, args.scenarios, args, label, unsampled=unsampled,
                          cpp_plant_path=cpp_plant_path)  # fmt: skip
    if args.bound:
        for variant in ("noop", "reads"):
            bounds = _run_worker(pythonpath, args.scenarios, args, label, variant, unsampled,
                                 cpp_plant_path)  # fmt: skip
            for r, b in zip(results, bounds, strict=True):
                r[f"bound_{variant}"] = b
    return results


def _checkout(ref, into):
    rev = subprocess.run(
        ["git", "-C", str(REPO), "rev-parse", "--short", ref],
        check=True, capture_output=True, text=True,
    ).stdout.strip()  # fmt: skip
    archive = subprocess.Popen(["git", "-C", str(REPO), "archive", rev], stdout=subprocess.PIPE)
    subprocess.run(["tar", "-x", "-C", str(into)], stdin=archive.stdout, check=True)
    archive.wait()
    return rev


def _print(results_by_label, blocks=True):
    labels = list(results_by_label)
    print()
    head = (f"{'scenario':16} {'version':10} {'sim s':>7} {'wall s':>7} {'RTF':>7} {'goal':>5} "
            f"{'floor':>7} {'floor+sinks':>11} {'sinks':>5} {'RTF/floor':>9} {'CPU RTF':>8} "
            f"{'CPU floor':>9} {'CPU ratio':>9} {'floor off':>9} {'RTF/off':>7} "
            f"{'goal':>5}")  # fmt: skip
    print(head)
    print("-" * len(head))
    names = [r["scenario"] for r in results_by_label[labels[0]]]
    for i, name in enumerate(names):
        for label in labels:
            r = results_by_label[label][i]
            print(
                f"{name:16} {label:10} {r['sim_time_s']:7.1f} {r['flight_wall_s']:7.2f} "
                f"{r['rtf']:6.1f}x {GOALS.get(name, 0):4.0f}x {r['floor_rtf']:6.1f}x "
                f"{r['floor_sinks_rtf']:10.1f}x {r['n_sinks']:5d} {r['ratio_to_floor']:9.3f}"
                + (
                    f" {r['cpu_rtf']:7.1f}x {r['floor_cpu_rtf']:8.1f}x "
                    f"{r['cpu_ratio_to_floor']:9.3f}"
                    if "cpu_rtf" in r
                    else ""
                )
                + (
                    f" {r['floor_off_rtf']:8.1f}x {r['ratio_to_floor_off']:7.3f} "
                    f"{GOALS_OFF.get(name, 0):5.2f}"
                    if "floor_off_rtf" in r
                    else ""
                )
                + ("" if r["status"] == "completed" else f"  ({r['status']})")
            )
    if any("bound_noop" in r for rs in results_by_label.values() for r in rs):
        print("\nstructure bound: the same diagram with every Python callback doing no work "
              "(--bound)")  # fmt: skip
        head = (f"{'scenario':16} {'version':10} {'RTF':>7} {'noop':>7} {'reads':>7} "
                f"{'floor':>7} {'RTF/floor':>9} {'noop/floor':>10} {'reads/floor':>11} "
                f"{'noop µs/step':>12} {'reads µs/step':>13}")  # fmt: skip
        print(head)
        print("-" * len(head))
        for i, name in enumerate(names):
            for label in labels:
                r = results_by_label[label][i]
                if "bound_noop" not in r:
                    continue
                n, d = r["bound_noop"], r["bound_reads"]
                print(f"{name:16} {label:10} {r['rtf']:6.1f}x {n['rtf']:6.1f}x {d['rtf']:6.1f}x "
                      f"{r['floor_rtf']:6.1f}x {r['ratio_to_floor']:9.3f} "
                      f"{n['rtf'] / r['floor_rtf']:10.3f} {d['rtf'] / r['floor_rtf']:11.3f} "
                      f"{n['us_per_step']:12.1f} {d['us_per_step']:13.1f}")  # fmt: skip
    if not blocks:
        return
    for i, name in enumerate(names):
        for label in labels:
            r = results_by_label[label][i]
            print(
                f"\n{name} [{label}]: cost per plant step over {r['blocks_sim_time_s']:.1f} s "
                f"(instrumented: {r['blocks_wall_us_per_step']:.1f} µs/step wall, "
                f"{r['python_us_per_step']:.1f} µs/step in Python callbacks)"
            )
            print(f"  {'block':22} {'callback':34} {'calls/step':>10} {'µs/step':>8} "
                  f"{'µs/call':>8}")  # fmt: skip
            for block, cb, calls, us_step, us_call in r["blocks"]:
                print(f"  {block:22} {cb[:34]:34} {calls:10.3f} {us_step:8.2f} {us_call:8.2f}")
            rest = r["blocks_wall_us_per_step"] - r["python_us_per_step"]
            print(f"  {'C++ and framework':57} {'':10} {rest:8.2f}")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenarios", nargs="*", default=list(DEFAULT_SCENARIOS))
    p.add_argument("--duration", type=float, help="cap on every flight (s)")
    p.add_argument("--blocks-duration", type=float, default=20.0,
                   help="cap on the instrumented flight (s, default 20)")  # fmt: skip
    p.add_argument("--baseline", metavar="REF", help="also measure git ref REF (before/after)")
    p.add_argument("--json", metavar="FILE", help="write all results as JSON")
    p.add_argument("--no-blocks", action="store_true", help="omit the per-block tables")
    p.add_argument("--profile", action="store_true",
                   help="cProfile one flight of the first scenario instead")  # fmt: skip
    p.add_argument("--bound", action="store_true",
                   help="also fly each scenario's structure bound (no-op callbacks)")  # fmt: skip
    p.add_argument("--bound-duration", type=float, default=20.0,
                   help="cap on the structure-bound flights (s, default 20)")  # fmt: skip
    p.add_argument("--unsampled", action="store_true",
                   help="also fly this checkout with add_plant(sampled_output_ports=False) "
                        "(version 'unsampled': other flights, the control-rate blocks reading "
                        "the plant one step earlier): what that structure would give")  # fmt: skip
    p.add_argument("--cpp-plant-path", action="store_true",
                   help="also fly this checkout with the plant-rate path in C++ (version "
                        "'cpp-plant-path', benchmarks/cpp_plant_path.py: other flights): what "
                        "no Python callback on the 1 ms step would give")  # fmt: skip
    p.add_argument("--worker-json", help=argparse.SUPPRESS)
    p.add_argument("--worker-cpp-plant-path", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--worker-unsampled", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--skeleton", choices=("noop", "reads", "tax"), help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker_json:
        return worker(args)
    if args.profile:
        return profile(args.scenarios[0], args.duration)
    results = {}
    results["after"] = _measure_version(REPO, args, "after")
    if args.unsampled:
        results["unsampled"] = _measure_version(REPO, args, "unsampled", unsampled=True)
    if args.cpp_plant_path:
        results["cpp-plant-path"] = _measure_version(REPO, args, "cpp-plant-path",
                                                     cpp_plant_path=True)  # fmt: skip
    if args.baseline:
        with tempfile.TemporaryDirectory(prefix="flight-speed-") as tmp:
            rev = _checkout(args.baseline, tmp)
            results[rev] = _measure_version(tmp, args, rev)
    tax = _run_worker(REPO, [], args, "pydrake", "tax") if args.bound else None
    print(f"\nmachine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at the end")
    _print(results, blocks=not args.no_blocks)
    if tax:
        print(f"\npydrake's cost of a leaf that only exists ({tax['n']} empty leaves, no ports or "
              f"events): GetWitnessFunctions {tax['witness_us_per_python_leaf']:.2f} µs per "
              f"Python leaf, {tax['witness_us_per_c++_leaf']:.2f} µs per C++ leaf; bare "
              f"LARGE_AM plant {tax['plant_us_per_step_alone']:.1f} µs/step alone, "
              f"{tax['plant_us_per_step_python']:.1f} beside them as Python leaves, "
              f"{tax['plant_us_per_step_c++']:.1f} as C++ Gains")  # fmt: skip
        results["leaf_tax"] = tax
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))


def profile(name, duration):
    import cProfile
    import pstats

    from aerialftc.scenario import load_scenario

    s = load_scenario(name)
    if duration:
        s = s.replace(duration=min(duration, s.duration))
    _fly(s.replace(duration=min(0.2, s.duration)))
    from aerialftc.diagrams.flight import make_ftc_diagram, simulate

    built = make_ftc_diagram(s)
    prof = cProfile.Profile()
    log = prof.runcall(simulate, built)
    print(f"{name}: {log.status}, {log.sim_time_s:.1f} s in {log.wall_time_s:.2f} s wall "
          f"under cProfile")  # fmt: skip
    pstats.Stats(prof).sort_stats("tottime").print_stats(25)


if __name__ == "__main__":
    sys.exit(main())
