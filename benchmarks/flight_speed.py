"""Wall time and real-time factor of a full-diagram flight (default: sample-mission).

Run: ``python benchmarks/flight_speed.py [SCENARIO] [--duration S] [--profile]``. Prints the
wall time, the real-time factor and, with --profile, the ten most expensive callbacks.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats

from aerialftc.diagrams.flight import make_ftc_diagram, simulate
from aerialftc.scenario import load_scenario


def main():
    p = argparse.ArgumentParser()
    p.add_argument("scenario", nargs="?", default="sample-mission")
    p.add_argument("--duration", type=float)
    p.add_argument("--time-step", type=float, help="plant time step (0 = continuous)")
    p.add_argument("--profile", action="store_true")
    a = p.parse_args()
    s = load_scenario(a.scenario)
    if a.duration:
        s = s.replace(duration=a.duration)
    if a.time_step is not None:
        s = s.replace(time_step=a.time_step)
    built = make_ftc_diagram(s)
    if a.profile:
        prof = cProfile.Profile()
        log = prof.runcall(simulate, built)
    else:
        log = simulate(built)
    print(
        f"{s.name}: {log.status}, {log.sim_time_s:.1f} s simulated in {log.wall_time_s:.2f} s "
        f"wall: {log.sim_time_s / log.wall_time_s:.2f}x real time "
        f"(plant time step {s.time_step}, control period {s.control_period})"
    )
    if a.profile:
        pstats.Stats(prof).sort_stats("tottime").print_stats(10)


if __name__ == "__main__":
    main()
