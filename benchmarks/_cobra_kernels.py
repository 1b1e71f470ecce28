"""Measurements shared by the cobra benchmarks (``bench_cobra.py``): wall, CPU and compiler time
with the load, one evaluation of the derivative kernels, and ``--induced``: the cobra with each
induced-flow model side by side (``bench_cobra.py`` module docstring)."""
from __future__ import annotations

import os
import resource
import time
from contextlib import contextmanager

import numpy as np

from gkflight.dynamics.aircraft import build_aircraft
from gkflight.ocp.cobra import build_cobra

__all__ = ["FROZEN", "IMAGES_COMPUTED", "clock", "evaluation_cpu_times", "frozen_influence", "images_computed",
           "induced_main", "since"]


def evaluation_cpu_times(problem, guess, repeats=3):
    """{name: (wall, CPU)} of one evaluation of g+jac_g and hess_lag, each the least of ``repeats``
    (CPU: this process's, every thread's; on a loaded machine the CPU time is the cost)."""
    ms = problem.transcription
    y0, q = guess / ms.nominal, ms.model_parameter
    _, functions, _, _, _ = ms.nlp_problem()
    lam = np.ones(ms.solver().n_g)
    calls = {"g+jac_g": lambda: functions["jac_g"](y0, q), "hess_lag": lambda: functions["hess_lag"](y0, q, 1.0, lam)}
    out = {}
    for name, call in calls.items():
        times = []
        for _ in range(repeats):
            wall, cpu = time.perf_counter(), time.process_time()
            call()
            times.append((time.perf_counter() - wall, time.process_time() - cpu))
        out[name] = (min(t[0] for t in times), min(t[1] for t in times))
    return out


def clock():
    """(wall, own CPU, children's CPU (the C compiler), 1-min load) now."""
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.perf_counter(), time.process_time(), children.ru_utime + children.ru_stime, os.getloadavg()[0]


def since(start) -> str:
    now = clock()
    return (f"wall {now[0] - start[0]:.1f} s, CPU {now[1] - start[1]:.1f} s" +
            (f" + compiler {now[2] - start[2]:.1f} s" if now[2] - start[2] > 0.05 else "") +
            f" (load {start[3]:.1f} -> {now[3]:.1f})")


#: ``--induced`` label suffix of the diagnostic: the lifting line's influence held at the zero-joint-angle
#: geometry (not a model of the aircraft: what the influence's joint dependence costs)
FROZEN = "frozen-influence"


@contextmanager
def frozen_influence(active: bool):
    """While ``active``, aircraft built (and their parametric steps) see the lifting line's influence at
    the zero-joint-angle geometry, whatever the node's joint angles (a diagnostic of ``--induced``)."""
    if not active:
        yield
        return
    import casadi as ca
    from gkflight.dynamics.aero_model import AeroModel
    from gkflight.dynamics.layouts import CONTROLS
    original = AeroModel.node_influence
    still = ca.DM.zeros(CONTROLS.joints.stop - CONTROLS.joints.start)
    AeroModel.node_influence = lambda self, joints: original(self, still)
    try:
        yield
    finally:
        AeroModel.node_influence = original


#: ``--induced`` label suffix of the path before the mirror images' flows were reflected: in symmetric
#: flight every strip's flow computed (``AeroModel.mirrored`` without images)
IMAGES_COMPUTED = "images-computed"


@contextmanager
def images_computed(active: bool):
    """While ``active``, the designer's symmetric-flight Functions built compute every strip's flow
    (no mirror images: the path before ``Aircraft.symmetric`` reflected them)."""
    if not active:
        yield
        return
    from gkflight.dynamics import aero_model
    original = aero_model.mirror_images
    aero_model.mirror_images = lambda strips: {}
    try:
        yield
    finally:
        aero_model.mirror_images = original


def induced_main(args, config, spec):
    """The cobra with each induced-flow model of ``--induced`` side by side (module docstring)."""
    models = [m for m in args.induced.split(",") if m]
    print(f"cobra with the induced-flow models {', '.join(models)}, {args.aero}, strips {args.strips}, "
          f"N = {spec.n_intervals} x M = {spec.steps_per_interval}" + (", compiled split (-O0)" if args.compile
                                                                        else ", uncompiled"), flush=True)
    rows = []
    for label in models:
        induced, _, diagnostic = label.partition(":")
        with frozen_influence(FROZEN in diagnostic.split("+")), images_computed(IMAGES_COMPUTED in diagnostic.split("+")):
            start = clock()
            aircraft = build_aircraft(config.replace(induced=induced), aero=args.aero, h=spec.h)
            aircraft_s = since(start)
            start = clock()
            problem = build_cobra(aircraft, spec, compile_kernels=args.compile,
                                  kernel_blocks="auto" if args.compile else 1)
            built = since(start)
        ms = problem.transcription
        start = clock()
        guess = problem.initial_guess()
        ms.scale_constraints(guess / ms.nominal, ms.model_parameter)
        ms.solver()
        setup = since(start)
        sizes = ms.groups[0].kernel_sizes
        times = evaluation_cpu_times(problem, guess)
        rows.append((label, times))
        print(f"[{label}] {ms.model.n_x} states a node ({aircraft.state_layout.n_gamma} circulations in the "
              f"aircraft's state), {ms.n_w} variables, {ms.solver().n_g} constraints; Hessian "
              f"{sizes.get('hessian', 0)} / Jacobian {sizes.get('jacobian', 0)} / residual {sizes.get('residual', 0)} "
              f"instructions a step (merged or split: {sum(sizes['hessian_blocks'])} in {len(sizes['hessian_blocks'])} "
              f"/ {sum(sizes['jacobian_blocks'])} in {len(sizes['jacobian_blocks'])} blocks); aircraft {aircraft_s}, "
              f"kernels {built} (C compile {ms.compile_time_s:.1f} s), set-up {setup}; one evaluation (wall / CPU): "
              f"g+jac_g " + " s, hess_lag ".join(f"{w:.4f} / {c:.4f}" for w, c in times.values()) + " s", flush=True)
    first, reference = rows[0]
    for induced, times in rows[1:]:
        print(f"{induced} against {first} (CPU): g+jac_g {times['g+jac_g'][1] / reference['g+jac_g'][1]:.2f}x, "
              f"hess_lag {times['hess_lag'][1] / reference['hess_lag'][1]:.2f}x", flush=True)
