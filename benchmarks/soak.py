"""A soak: a scenario flown back to back in one process for an hour of flight (or more), with
the resident memory sampled, in either engine. Memory must not grow from flight to flight.

Each flight is what ``aerialftc fly`` does without writing a run directory: the Drake diagram
simulated (``--engine drake``; one diagram built once and flown again and again, or with
``--rebuild`` built anew for every flight) or the fast engine's flight with its detail logs
(``--engine fast``); its log is dropped before the next.

``--rebuild`` shows pydrake 1.51's own leak: it never frees a Python LeafSystem nor the Diagram
holding one (≈ 2 MB per FTC diagram built here; :data:`aerialftc.jit.TASKS_PER_WORKER`), which
the library's process pools bound by replacing their workers. A thread samples the process's
resident set (``VmRSS`` of ``/proc/self/status``) every ``--interval`` seconds, and after each
flight it is read again after a garbage collection. The first flight carries the one-off costs
(kernel loading, Drake's first allocations), so growth is measured from the end of the first
flight to the end of the last, and as a least-squares slope over flights 2..N.

Run::

    python benchmarks/soak.py --engine fast  farm-coverage --hours 1
    python benchmarks/soak.py --engine drake farm-coverage --hours 1 --json /tmp/soak-drake.json

Prints one line per flight and a summary; ``--json`` writes the samples. Exit 1 when the
growth from flight 2 to the last is over ``--max-growth-mb`` (default 20 MB).
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
import threading
import time


def rss_mb() -> float:
    """The resident set of this process, MB (Linux)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def fly_once(engine: str, scenario, built=None):
    if engine == "fast":
        from aerialftc import engine as fast

        return fast.fly(scenario)
    from aerialftc.diagrams.flight import make_ftc_diagram, simulate

    return simulate(built if built is not None else make_ftc_diagram(scenario))


def soak(name: str, engine: str, hours: float, interval: float, rebuild: bool = False) -> dict:
    from aerialftc.diagrams.flight import make_ftc_diagram
    from aerialftc.scenario import load_scenario

    scenario = load_scenario(name)
    built = make_ftc_diagram(scenario) if engine == "drake" and not rebuild else None
    samples, stop = [], threading.Event()
    t0 = time.perf_counter()

    def sample():
        while not stop.wait(interval):
            samples.append((time.perf_counter() - t0, rss_mb()))

    thread = threading.Thread(target=sample, daemon=True)
    thread.start()
    flights, flown = [], 0.0
    start_rss = rss_mb()
    try:
        while flown < hours * 3600.0 - 1e-9:
            w0 = time.perf_counter()
            log = fly_once(engine, scenario, built)
            status, sim = log.status, float(log.sim_time_s)
            del log
            gc.collect()
            flown += sim
            row = {"flight": len(flights) + 1, "status": status, "sim_time_s": sim,
                   "wall_s": time.perf_counter() - w0, "rss_mb": rss_mb(),
                   "flown_s": flown}  # fmt: skip
            flights.append(row)
            print(f"flight {row['flight']:3d}: {status}, {sim:.1f} s sim in {row['wall_s']:.1f} s,"
                  f" RSS {row['rss_mb']:.1f} MB (flown {flown / 3600:.3f} h)", flush=True)
            if sim <= 0:
                break
    finally:
        stop.set()
        thread.join()
    rss = [f["rss_mb"] for f in flights]
    slope = 0.0
    if len(rss) >= 3:
        n = range(2, len(rss) + 1)
        mx, my = sum(n) / len(n), sum(rss[1:]) / len(n)
        slope = sum((x - mx) * (y - my) for x, y in zip(n, rss[1:], strict=True)) / sum(
            (x - mx) ** 2 for x in n
        )
    peak = max([r for _, r in samples] + rss)
    second = rss[min(1, len(rss) - 1)]
    return {
        "scenario": name, "engine": engine, "rebuild": rebuild, "flights": flights,
        "samples": samples,
        "rss_start_mb": start_rss, "rss_after_first_mb": rss[0], "rss_last_mb": rss[-1],
        "rss_peak_mb": peak, "rss_after_second_mb": second,
        "growth_mb": rss[-1] - second, "slope_mb_per_flight": slope,
        "flown_h": flown / 3600.0, "wall_s": time.perf_counter() - t0,
    }  # fmt: skip


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("scenario", nargs="?", default="farm-coverage")
    p.add_argument("--engine", choices=("fast", "drake"), default="fast")
    p.add_argument("--hours", type=float, default=1.0, help="flight time to fly, h")
    p.add_argument("--interval", type=float, default=1.0, help="RSS sampling period, s")
    p.add_argument("--max-growth-mb", type=float, default=20.0)
    p.add_argument("--rebuild", action="store_true",
                   help="drake: build the diagram anew for every flight")  # fmt: skip
    p.add_argument("--json", help="write the flights and samples here")
    a = p.parse_args(argv)
    if not a.hours > 0 or not a.interval > 0:
        p.error("--hours and --interval must be > 0")
    r = soak(a.scenario, a.engine, a.hours, a.interval, a.rebuild)
    mode = ", a diagram per flight" if a.rebuild and a.engine == "drake" else ""
    print(f"{a.scenario} ({a.engine}{mode}): {len(r['flights'])} flights, "
          f"{r['flown_h']:.3f} h flown in {r['wall_s']:.0f} s; RSS {r['rss_start_mb']:.1f} MB "
          f"at start, "
          f"{r['rss_after_first_mb']:.1f} after flight 1, {r['rss_after_second_mb']:.1f} after "
          f"flight 2, {r['rss_last_mb']:.1f} after the last (growth from flight 2 "
          f"{r['growth_mb']:+.1f} MB, slope {r['slope_mb_per_flight']:+.2f} MB/flight), "
          f"peak {r['rss_peak_mb']:.1f}")  # fmt: skip
    if a.json:
        with open(a.json, "w") as f:
            json.dump(r, f, indent=1)
    return 1 if r["growth_mb"] > a.max_growth_mb else 0


if __name__ == "__main__":
    sys.exit(main())
