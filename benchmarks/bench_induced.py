"""Fast rollout (``simulate(..., compile=True)``) of the default aircraft (40 strips, GK, h = 1 ms,
pitch-up schedule from level trim at 15 m/s) with strip theory, the lifting line
(``induced = "lifting-line"``) and the unsteady lifting line (``"unsteady-lifting-line"``), side by
side: steps/s (wall, best and worst of the repeats, and CPU), the first compile, the Newton solve's
size, its Jacobian and residual evaluations per step, the SX instructions of the compiled kernels
(per step: fk_param, fk_geom when the node joint angles change, fk_res per residual, fk_jac per
Jacobian, fk_out once; fk_geom without the influence entries that the compiled loop fk_influence
computes, N^2 pairs of horseshoes, not SX instructions), and whether the whole pitch-up (3 s, into the deep stall) flies.

``--designer`` (instead of the rollouts): the GK cobra transcription (40 strips, h = 10 ms, ``ocp.cobra.build_cobra``) with
and without the lifting line: its per-stage kernels' SX instructions (residual, Jacobian, Hessian of
the Lagrangian) and their ratio; ``--evaluate`` adds one Hessian evaluation (CPU s, uncompiled) at
the initial guess.

``--before PYTHON``: each model is measured first by PYTHON (the interpreter of another checkout,
main's code, running its own ``bench_induced.measure``), then by this checkout, side by side.

    python benchmarks/bench_induced.py [--repeats 3] [--duration 0.8] [--cache-dir DIR] [--models none,...]
                                       [--before PYTHON] [--designer [--evaluate]]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from _timing import recorded

from gkflight.cases.paths import DEFAULT_AIRCRAFT, PITCH_UP_SCHEDULE
from gkflight.dynamics import simulate as sim
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.dynamics.layouts import CONTROLS
from gkflight.dynamics.fast_rollout import (INFLUENCE_CACHED, STAT_NAMES, derive_kernel, fast_kernel,
                                            influence_pairs_function)
from gkflight.dynamics.schedule import ControlSchedule, node_controls
from gkflight.ocp.trim import level_flight_start


def whole_pitch_up(aircraft, x0, schedule, cache_dir) -> str:
    """"to the end" or "fails at step k" for the whole 3 s pitch-up, compiled."""
    try:
        sim.simulate(aircraft, x0, schedule, float(schedule.time_s[-1]), compile=True, cache_dir=cache_dir)
    except sim.SimulationError as error:
        return f"fails at step {error.step}"
    return "to the end"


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
                per_step=dict(zip(STAT_NAMES, stats[0] / steps)), sizes=kernel_sizes(aircraft, per_step),
                whole=whole_pitch_up(aircraft, x0, schedule, cache_dir))


def before(python: str, induced: str, duration: float, repeats: int, cache_dir: str) -> dict:
    """``measure`` by another checkout's code (its interpreter ``python``; the compile cache is keyed
    on the code, so it can be shared)."""
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); import bench_induced as b; "
            "print(json.dumps(b.measure(sys.argv[2], float(sys.argv[3]), int(sys.argv[4]), sys.argv[5])))")
    where = subprocess.run([python, "-c", "import gkflight.dynamics as d, os; print(os.path.realpath(d.__file__))"],
                           capture_output=True, text=True, check=True).stdout.strip()
    benchmarks = os.path.join(os.path.dirname(os.path.dirname(where)), "benchmarks")  # checkout/dynamics/__init__.py
    out = subprocess.run([python, "-c", code, benchmarks, induced, str(duration), str(repeats), cache_dir],
                         capture_output=True,
                         text=True, check=True, stdin=subprocess.DEVNULL).stdout
    return json.loads(out.strip().splitlines()[-1])


def kernel_sizes(aircraft, per_step) -> dict:
    """SX instructions of the fast kernels, and the share of steps whose node joint angles change
    (fk_geom's evaluations)."""
    cached = ("c", CONTROLS.angles) if aircraft.config.induced in INFLUENCE_CACHED else None
    pairs = influence_pairs_function(aircraft) if cached else None  # fk_geom without the W entries fk_influence computes
    kernels = derive_kernel(aircraft.rollout_step, aircraft.integrator_step, cached, pairs)
    c = per_step["c"][:, CONTROLS.angles]
    moving = float(np.mean(np.any(np.diff(c, axis=0) != 0, axis=1))) if cached else 0.0
    return dict(param=kernels.param.n_instructions(), geom=kernels.geom.n_instructions(),
                res=kernels.res.n_instructions(), jac=kernels.jac.n_instructions(),
                out=kernels.out.n_instructions(), moving=moving)


def designer(induced: str, evaluate: bool) -> dict:
    """Per-stage kernel sizes of the GK cobra transcription (and one Hessian evaluation)."""
    from bench_cobra import evaluation_cpu_times
    from gkflight.ocp.cobra import CobraSpec, build_cobra

    spec = CobraSpec()
    start = time.process_time()
    problem = build_cobra(build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).replace(induced=induced), aero="gk",
                                         h=spec.h), spec)
    out = dict(problem.transcription.groups[0].kernel_sizes, build=time.process_time() - start)
    if evaluate:
        out["hess_cpu"] = evaluation_cpu_times(problem, problem.initial_guess(), repeats=1)["hess_lag"][1]
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=0.8,
                        help="simulated seconds per timed rollout (the steady lifting line fails past 0.85 s)")
    parser.add_argument("--cache-dir", default=None, help="compile cache (default: a fresh temporary folder)")
    parser.add_argument("--models", default="none,lifting-line,unsteady-lifting-line",
                        help="the induced options measured, comma-separated")
    parser.add_argument("--before", default=None,
                        help="the Python of another checkout: each model measured by its code first")
    parser.add_argument("--designer", action="store_true", help="the cobra transcription's kernel sizes instead")
    parser.add_argument("--evaluate", action="store_true", help="with --designer: one Hessian evaluation each")
    args = parser.parse_args(argv)
    cache_dir = args.cache_dir or tempfile.mkdtemp(prefix="gkflight_bench_induced_")
    if args.designer:
        return design_costs(args.evaluate)
    with recorded("fast rollout with the lifting line"):
        print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; default aircraft, GK, h = 1 ms, "
              f"pitch-up {args.duration:g} s; rates: best (worst) of {args.repeats} wall, best CPU; "
              f"first call includes the compile")
        print("induced                strips  Newton unknowns  steps/s wall (worst)   steps/s cpu   first call s   "
              "per step: Jacobians  residuals   whole pitch-up")
        results = {}
        for induced in args.models.split(","):
            for label in (("before", "after") if args.before else ("",)):
                r = results[(induced, label)] = (before(args.before, induced, args.duration, args.repeats, cache_dir)
                                                 if label == "before" else
                                                 measure(induced, args.duration, args.repeats, cache_dir))
                print(f"{(induced + ' ' + label).strip():21s}  {r['strips']:6d}  {r['unknowns']:15d}  {r['best']:10,.0f} ({r['worst']:7,.0f})  "
                  f"{r['cpu']:12,.0f}  {r['first']:13.1f}   {r['per_step']['jacobians']:19.3f}  "
                      f"{r['per_step']['residuals']:9.2f}   {r['whole']}", flush=True)
        print("kernel instructions: fk_param  fk_geom (steps with moving joints)  fk_res  fk_jac  fk_out;  "
              "per step (param + moving geom + residuals res + Jacobians jac + out)")
        for (induced, label), r in results.items():
            z, n = r["sizes"], r["per_step"]
            induced = (induced + " " + label).strip()
            total = z["param"] + z["moving"] * z["geom"] + n["residuals"] * z["res"] + n["jacobians"] * z["jac"] + z["out"]
            print(f"{induced:21s}  {z['param']:8,d}  {z['geom']:8,d} ({z['moving']:.3f})  {z['res']:8,d}  {z['jac']:9,d}  "
                  f"{z['out']:7,d};  {total:11,.0f}", flush=True)
        for (induced, label), r in results.items():
            if induced != "none" and ("none", label) in results:
                ratio = r["cpu"] / results[("none", label)]["cpu"]
                print(f"{(induced + ' ' + label).strip()} / strip theory: steps/s (best CPU) {ratio:.3f}")


def design_costs(evaluate: bool) -> None:
    """The ``--designer`` run, its own section of RESULTS.md."""
    with recorded("the lifting line in the designer"):
        print("GK cobra (40 strips, h = 10 ms): per-stage kernel instructions residual  Jacobian  Hessian;  "
              "build CPU s" + (";  one Hessian evaluation CPU s" if evaluate else ""))
        stages = {}
        for induced in ("none", "lifting-line"):
            d = stages[induced] = designer(induced, evaluate)
            extra = f";  {d['hess_cpu']:.2f}" if evaluate else ""
            print(f"{induced:13s}  {d['residual']:10,d}  {d['jacobian']:11,d}  {d['hessian']:12,d};  "
                  f"{d['build']:.0f}{extra}", flush=True)
        ratio = stages["lifting-line"]["hessian"] / stages["none"]["hessian"]
        print(f"Hessian kernel, lifting line / strip theory: {ratio:.2f}"
              + (f" (evaluation {stages['lifting-line']['hess_cpu'] / stages['none']['hess_cpu']:.2f})"
                 if evaluate else ""))


if __name__ == "__main__":
    main()
