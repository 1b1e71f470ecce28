"""Benchmark: steps/s of the compiled aircraft rollout (GK on every strip, h = 1 ms).

The aircraft flies the shipped pitch-up manoeuvre (cases/schedules/pitch_up.json: through
stall and back, 3 s), not steady flight: the level-flight start is an exact fixed point of
the step, where Newton's first guess is already the solution and steps cost less.

Run: python benchmarks/bench_aircraft.py [--quick]
Prints compile time (first build, then the cached load), steps/s of the compiled and the
uncompiled (CasADi virtual machine) rollout for the default aircraft and for 10, 20, 40
and 80 strips.  Single-threaded (one core).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # runnable from a checkout
import _checkout  # noqa: E402,F401  (gkflight.* -> this checkout)


from gkflight.cases.paths import DEFAULT_AIRCRAFT, PITCH_UP_SCHEDULE  # noqa: E402
from gkflight.dynamics import simulate as sim  # noqa: E402
from gkflight.dynamics.schedule import ControlSchedule, node_controls  # noqa: E402
from gkflight.dynamics.aircraft import build_aircraft  # noqa: E402
from gkflight.dynamics.airframe import load_aircraft  # noqa: E402
from gkflight.ocp.trim import level_flight_start  # noqa: E402

# (wing strips per side, horizontal tail, vertical tail) -> total strips
STRIP_SPLITS = {10: (3, 2, 2), 20: (7, 4, 2), 40: (15, 6, 4), 80: (32, 10, 6)}


SCHEDULE = PITCH_UP_SCHEDULE


def measure(config, h=1e-3, steps=3000, chunk=1000, compile=True, cache_dir=None):
    build_start = time.perf_counter()
    aircraft = build_aircraft(config, aero="gk", h=h)
    build_time = time.perf_counter() - build_start
    x0, _ = level_flight_start(aircraft, 15.0)
    controls = node_controls(ControlSchedule.load(SCHEDULE), steps, h)
    compile_start = time.perf_counter()
    sim.chunk_function(aircraft, chunk, compile=compile, cache_dir=cache_dir)
    compile_time = time.perf_counter() - compile_start
    sim.rollout_aircraft(aircraft, x0, controls[: chunk + 3], chunk, chunk=chunk, compile=compile, cache_dir=cache_dir)
    wall = float("inf")
    for _ in range(3):  # best of 3: the machine is shared and noisy
        start = time.perf_counter()
        sim.rollout_aircraft(aircraft, x0, controls, steps, chunk=chunk, compile=compile, cache_dir=cache_dir)
        wall = min(wall, time.perf_counter() - start)
    return aircraft, build_time, compile_time, steps / wall


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer steps")
    parser.add_argument("--cache-dir", default=None, help="compile cache (default: a fresh temporary folder)")
    args = parser.parse_args(argv)
    steps = 1000 if args.quick else 3000
    cache_dir = args.cache_dir or tempfile.mkdtemp(prefix="gkflight_bench_")
    base = load_aircraft(DEFAULT_AIRCRAFT)
    print(f"default aircraft {base.name}: {base.strip_count} strips, h = 1 ms, GK on every strip, "
          f"pitch-up manoeuvre ({steps} steps)")
    aircraft, build, compile_first, rate = measure(base, steps=steps, cache_dir=cache_dir)
    sim._CHUNK_CACHE.clear()
    _, _, compile_cached, _ = measure(base, steps=1000, cache_dir=cache_dir)
    _, _, _, rate_vm = measure(base, steps=max(steps // 5, 1000), compile=False)
    print(f"  build (symbolic) {build:.2f} s, compile {compile_first:.1f} s first, "
          f"{compile_cached:.2f} s cached ({cache_dir})")
    print(f"  compiled rollout: {rate:,.0f} steps/s ({rate / 1000:.1f}x real time); "
          f"uncompiled: {rate_vm:,.0f} steps/s")
    print("strips  steps/s(compiled)  steps/s(uncompiled)  compile_s")
    for total, (wing, ht, vt) in STRIP_SPLITS.items():
        config = base.with_strips(wing, ht, vt)
        sim._CHUNK_CACHE.clear()
        _, _, ctime, r_c = measure(config, steps=steps, cache_dir=cache_dir)
        _, _, _, r_u = measure(config, steps=max(steps // 5, 1000), compile=False)
        print(f"{config.strip_count:6d}  {r_c:17,.0f}  {r_u:19,.0f}  {ctime:9.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
