"""Fast rollout (``simulate(..., compile=True)``) of the default aircraft (40 strips, GK, h = 1 ms,
pitch-up schedule from level trim at 15 m/s) with strip theory and with the lifting line
(``induced = "lifting-line"``), side by side: steps/s (wall, best and worst of the repeats, and
CPU), the first compile, the Newton solve's size and its Jacobian and residual evaluations per step.

    python benchmarks/bench_induced.py [--repeats 3] [--duration 3] [--cache-dir DIR]
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from _timing import recorded

from gkflight.cases.paths import DEFAULT_AIRCRAFT, PITCH_UP_SCHEDULE
from gkflight.dynamics import simulate as sim
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.dynamics.fast_rollout import STAT_NAMES, fast_kernel
from gkflight.dynamics.schedule import ControlSchedule, node_controls
from gkflight.ocp.trim import level_flight_start


def measure(induced: str, duration: float, repeats: int, cache_dir: str) -> dict:
    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).replace(induced=induced), aero="gk", h=1e-3)
    x0, _ = level_flight_start(aircraft, 15.0)
    schedule = ControlSchedule.load(PITCH_UP_SCHEDULE)
    start = time.perf_counter()
    sim.simulate(aircraft, x0, schedule, duration, compile=True, cache_dir=cache_dir)
    first = time.perf_counter() - start
    steps = int(round(duration / aircraft.h))
    wall, cpu = [], []
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        sim.simulate(aircraft, x0, schedule, duration, compile=True, cache_dir=cache_dir)
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    kernel = fast_kernel(aircraft, cache_dir)
    stats = np.zeros((1, len(STAT_NAMES)), np.int64)
    per_step = sim.step_inputs(aircraft, node_controls(schedule, steps, aircraft.h), steps)
    kernel.rollout(x0.reshape(1, -1), [value[None] for value in per_step.values()], steps, stats=stats)
    return dict(strips=aircraft.n_strips, unknowns=6 + aircraft.step_residual.n_extra, best=steps / min(wall),
                worst=steps / max(wall), cpu=steps / min(cpu), first=first,
                per_step=dict(zip(STAT_NAMES, stats[0] / steps)))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=3.0, help="simulated seconds per rollout")
    parser.add_argument("--cache-dir", default=None, help="compile cache (default: a fresh temporary folder)")
    args = parser.parse_args(argv)
    cache_dir = args.cache_dir or tempfile.mkdtemp(prefix="gkflight_bench_induced_")
    with recorded("fast rollout with the lifting line"):
        print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; default aircraft, GK, h = 1 ms, "
              f"pitch-up {args.duration:g} s; rates: best (worst) of {args.repeats} wall, best CPU; "
              f"first call includes the compile")
        print("induced        strips  Newton unknowns  steps/s wall (worst)   steps/s cpu   first call s   "
              "per step: Jacobians  residuals")
        for induced in ("none", "lifting-line"):
            r = measure(induced, args.duration, args.repeats, cache_dir)
            print(f"{induced:13s}  {r['strips']:6d}  {r['unknowns']:15d}  {r['best']:10,.0f} ({r['worst']:7,.0f})  "
                  f"{r['cpu']:12,.0f}  {r['first']:13.1f}   {r['per_step']['jacobians']:19.3f}  "
                  f"{r['per_step']['residuals']:9.2f}", flush=True)


if __name__ == "__main__":
    main()
