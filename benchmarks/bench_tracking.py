"""Benchmark: tracking gains along the 40-strip GK cobra design, and the closed-loop fast rollout
against the open-loop one, side by side in one run, on the default aircraft with strip theory and
with the unsteady lifting line (``induced = "unsteady-lifting-line"``: the circulations in the
state, folded out of the law; docs/tracking.md, "Circulations").

Run: python benchmarks/bench_tracking.py [--design cases/cobra/gk_solution_40.npz] [--hold-s 3] [--repeats 3]
                                         [--before PYTHON]

1. Gains (``ocp.tracking.tracking_gains``) on the aircraft at the design's own step (h = 10 ms):
   the linearisation along the 3.5 s design (exact Jacobians of the step and the chart, built
   and evaluated) and the Riccati recursion, timed from the loaded design (the design's open-loop
   flight is not part of it).
2. Flying it at h = 1 ms, 40 strips: the same aircraft and kernel, the manoeuvre then ``--hold-s``
   of hold, open loop (the reference's node controls, no feedback) and closed loop (the
   tracker's law inside the compiled driver, every 10 ms), and open loop with the closed loop's
   flown controls (the same flight as the closed loop, bit for bit: the law's own cost, apart
   from the Newton work of another flight), best of ``--repeats``; the ratios are closed-loop
   steps/s over open-loop steps/s.  Compile times are excluded (the kernel and the law are
   compiled, or loaded from the compile cache, before timing).
Both aircraft fly the design's controls as their own reference (``load_design(check=False)``).
``--before PYTHON``: the gains (1. and the 1 ms ones) of each aircraft are first timed by another
checkout's code (PYTHON: the interpreter of that checkout's editable install, running this script's
timing), printed beside this checkout's.
Run it on one core (``taskset -c 0``) for comparable numbers.  Recorded in benchmarks/RESULTS.md.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np
from _timing import best_of, recorded

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics import simulate as sim
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.ocp import tracking as tk

DESIGN = DEFAULT_AIRCRAFT.parent.parent / "cobra" / "gk_solution_40.npz"
INDUCED = ("none", "unsteady-lifting-line")     # strip theory, then the circulations in the state


def timed_gains(config, design, h: float) -> tuple:
    """(aircraft, reference, gains, seconds of ``tracking_gains``) at step ``h`` on a fresh aircraft
    (the design's controls flown by the fast kernel below 10 ms)."""
    aircraft = build_aircraft(config, aero="gk", h=h)
    reference = tk.load_design(aircraft, design, check=False, compile=h < 0.01)   # its controls flown
    start = time.perf_counter()
    gains = tk.tracking_gains(aircraft, reference)
    return aircraft, reference, gains, time.perf_counter() - start


def gains_seconds(induced: str, design: str) -> dict:
    """Seconds of the gains at 10 ms and 1 ms on the default aircraft with ``induced`` (``--before``)."""
    config = load_aircraft(DEFAULT_AIRCRAFT).replace(induced=induced)
    return {"coarse": timed_gains(config, design, 0.01)[3], "fine": timed_gains(config, design, 1e-3)[3]}


def before(python: str, induced: str, design: str) -> dict:
    """:func:`gains_seconds` by another checkout's code (its interpreter ``python``), this script's timing."""
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); import bench_tracking as b; "
            "print(json.dumps(b.gains_seconds(sys.argv[2], sys.argv[3])))")
    out = subprocess.run([python, "-c", code, os.path.dirname(os.path.abspath(__file__)), induced, design],
                         capture_output=True, text=True, check=True, stdin=subprocess.DEVNULL).stdout
    return json.loads(out.strip().splitlines()[-1])


def measure(config, label: str, args) -> dict:
    """Gains at h = 10 ms and 1 ms and the three flights of the module docstring on ``config``."""
    old = before(args.before, config.induced, args.design) if args.before else None
    coarse, _, gains, elapsed = timed_gains(config, args.design, 0.01)
    if old:
        print(f"[{label}] before ({args.before}): gains at h = 10 ms {old['coarse']:.2f} s, "
              f"at 1 ms {old['fine']:.2f} s")
    print(f"[{label}] gains along {Path(args.design).name} ({coarse.n_strips} strips, GK, h = 10 ms, "
          f"{gains.n_periods} periods, z of {gains.gains.shape[2]}): {elapsed:.2f} s including the Jacobians "
          f"(target < 5 s)")
    aircraft, reference, fine, fine_s = timed_gains(config, args.design, 1e-3)      # compiles the fast kernel
    print(f"[{label}] gains at h = 1 ms, controller every {fine.period_s * 1e3:g} ms ({fine.n_periods} periods): "
          f"{fine_s:.2f} s")
    controller = fine.controller(aircraft)
    n = reference.steps + int(round(args.hold_s / aircraft.h))
    controls = controller.node_controls(n)
    x0 = reference.states[0]
    closed = sim.rollout_aircraft(aircraft, x0, None, n, compile=True, controller=controller)   # compiles the law
    flown = np.vstack([controls[:1], closed.controls, closed.controls[-1:]])       # nodes t_-1 .. t_{n+1}
    same = sim.rollout_aircraft(aircraft, x0, flown, n, compile=True)
    print(f"[{label}] open loop with the flown controls is the closed-loop flight: "
          f"{np.array_equal(same.states, closed.states)}")
    flights = {"open loop": lambda: sim.rollout_aircraft(aircraft, x0, controls, n, compile=True),
               "open loop, flown controls": lambda: sim.rollout_aircraft(aircraft, x0, flown, n, compile=True),
               "closed loop": lambda: sim.rollout_aircraft(aircraft, x0, None, n, compile=True,
                                                           controller=controller)}
    rates = {}
    for name, fly in flights.items():
        rates[name] = n / best_of(fly, args.repeats)
        print(f"[{label}] {name}: {n} steps ({reference.steps} manoeuvre + {args.hold_s:g} s hold) at h = 1 ms, "
              f"{aircraft.n_strips} strips: {rates[name]:,.0f} steps/s (best of {args.repeats})")
    print(f"[{label}] closed / open loop: {rates['closed loop'] / rates['open loop']:.3f} (target >= 0.67); "
          f"closed / open loop on the same flight: {rates['closed loop'] / rates['open loop, flown controls']:.3f}")
    return {"gains_s": elapsed, **rates}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design", default=str(DESIGN))
    parser.add_argument("--hold-s", type=float, default=3.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--before", default=None, help="the Python of another checkout: its gains timed first")
    args = parser.parse_args(argv)
    base = load_aircraft(DEFAULT_AIRCRAFT)
    results = {induced: measure(base.replace(induced=induced), induced, args) for induced in INDUCED}
    none, unsteady = (results[induced] for induced in INDUCED)
    print(f"unsteady lifting line / strip theory: gains time {unsteady['gains_s'] / none['gains_s']:.2f}x, "
          f"closed-loop rate {unsteady['closed loop'] / none['closed loop']:.3f}, open-loop rate "
          f"{unsteady['open loop'] / none['open loop']:.3f}")


if __name__ == "__main__":
    with recorded("bench_tracking.py"):
        main()
