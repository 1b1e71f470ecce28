"""Benchmark: the cobra OCP (ocp.cobra) - build, derivative evaluations, solve.

Run: python benchmarks/bench_cobra.py [--strips 15,6,4] [--h-ms 10] [--max-iter 500]
                                      [--nested] [--no-scaling] [--compile] [--warm] [--fatrop]
     python benchmarks/bench_cobra.py --aero gk [--strips 15,6,4] [--quasistatic FILE] [--scales 0.01,...,1]
                                      [--design FILE] [--compile] [--kernel-blocks auto] [--save FILE]
     python benchmarks/bench_cobra.py --aero gk --continuation 4,2,2 --compile --kernel-blocks auto
     python benchmarks/bench_cobra.py --multistart [--strips 15,6,4] [--seeds 0,1] [--save FILE] [--workers N] [--finish trim]
     python benchmarks/bench_cobra.py --compare [--strips 15,6,4] [--compile]
     python benchmarks/bench_cobra.py --kernels [--aero gk] [--strips 15,6,4] [--flags-list=-O0,-O1]
     python benchmarks/bench_cobra.py --layouts [--strips 4,2,2] [--compile]
     python benchmarks/bench_cobra.py --induced none,unsteady-lifting-line [--aero gk] [--strips 15,6,4] [--compile]

``--compare``: the quasistatic cobra cold from the trim rollout by the default strategy, the path
before (every strip's flow computed in symmetric flight) and today's (the mirror images' flows
reflected; on one thread, on every usable CPU, ``--compile`` also on the compiled whole kernels)
side by side in one run: build, solve wall and CPU time, the load, iterations, objective.  ``--kernels``: the derivative kernels' sizes, one
evaluation of each uncompiled (today's, the new merged ones, on 2 threads) and compiled split at
each flag set in an empty cache (compile wall and compiler CPU).  ``--layouts``: the GK cobra's
carried state in symmetric flight side by side, every GK state p (the layout before) and one of
each mirror pair (``ocp.state_reduction``): states a node, variables, the dynamics' Hessian and
Jacobian instructions a step, one evaluation of jac_g / hess_lag (uncompiled; ``--compile`` also
the compiled split kernels).

``--induced LIST``: the cobra (``--aero``) on the aircraft with each of the induced-flow models of
LIST (``AircraftConfig.induced``; ``MODEL:frozen-influence``, a diagnostic: the lifting line's influence
held at the zero-joint-angle geometry; ``MODEL:images-computed``, the path before: in symmetric flight every
strip's flow computed, not the mirror images' reflected; ``+`` joins the two) side by side in one run: the carried states a node, variables,
the dynamics' Hessian and Jacobian instructions a step, aircraft and kernel build, C compile
(``--compile``: split, -O0) and solver set-up times, one evaluation of jac_g / hess_lag (wall / CPU)
at each problem's trim rollout, and each model's cost against the first one's.

``--multistart``: the quasistatic cobra from every start of ``gkflight.ocp.multistart.default_starts``
(the trim rollout by the exact Hessian and by ``solve_two_phase`` with 100, 200, 600 quasi-Newton
iterations and with 200 at limited-memory histories 5, 10 and 50, perturbed rollouts of ``--seeds``,
the shipped design warm-started): every optimum's
objective, status, iterations, times, largest defect and constraint violation, and the best
converged one (``--save FILE``: its solution.npz, ``FILE`` with ``.json`` the optima).  ``--finish trim``:
the cobra with the trimmed finish of the shipped designs (its own RESULTS.md section).
``--workers N`` maps the starts on the campaign engine's Dask executor (0: serially).

``--continuation STRIPS`` (the GK cobra's cold-start benchmark, one command): the strip continuation cold from
the shipped quasistatic solution: the quasistatic design re-converged, the GK cobra at STRIPS by
``solve_two_phase``, then at ``--strips`` (default the full 40) from that design and its
multipliers (``guess_from_design``, ``duals_from_design``; ``--primal-only`` without them) by the
exact Hessian; every phase's build, C compile and solve apart, and the total.
``--kernel-blocks auto``: the derivative kernels split into small blocks (``--compile``: each its
own C unit, -O0 by default, ``--compile-flags``); the cache is ``$GKFLIGHT_CACHE`` (set it to a new
folder for a cold measurement).

``--aero gk``: the GK cobra converged cold from the quasistatic solution (``--quasistatic``, a
solution.npz of the quasistatic cobra of the same sizes; default the shipped one, re-converged
on the current model first, not timed as part of the GK solve) by ``solve_two_phase``
(quasi-Newton, then exact Hessian; ``--gk-solver homotopy``: the delay homotopy): build
(aircraft, kernels, solver) and solve reported apart, every homotopy step's iterations and
time, the time per iteration and where it goes.  ``--design FILE``: start instead from a GK
design of any strip count (a solution.npz, e.g. one solved at 12 strips) by
``guess_from_design`` (its rigid-body states and controls, p rolled out on this aircraft), with
the homotopy scales (default 1: one solve at the real delays); the strip continuation.

Prints N, M, h, variables, build time (symbolic kernels, solver set-up), one evaluation of
g, jac_g and hess_lag at the initial guess, and for the solve: status, iterations, time per
iteration and where it goes (IPOPT's own function-evaluation timers; the rest is the linear
solver and IPOPT's own work).  Options measure the choices: ``--nested`` the nested form
(one Jacobian and Hessian evaluation; M implicit steps per interval differentiated through
Newton), ``--no-scaling`` the solve without constraint-row scaling, ``--compile`` C-compiled
kernels (compile time and evaluation), ``--warm`` a primal-dual warm start from the solution,
``--fatrop`` the fatrop plugin on the same NLP (CasADi's derivatives: fatrop takes no custom ones).
Run it on one core (``taskset -c 0``); the machine is shared, timings vary.  Recorded in
benchmarks/RESULTS.md, one section per form (quasistatic, ``--aero gk``, ``--continuation``).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from _cobra_kernels import clock, evaluation_cpu_times, images_computed, induced_main, since
from _timing import best_of, recorded

from gkflight.dynamics.aircraft import build_aircraft
from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics.airframe import load_aircraft
from gkflight.ocp.cobra import CobraSpec, build_cobra
from gkflight.ocp.evaluation import design_metrics
from gkflight.ocp.kernels import kernel_blocks_for


def evaluation_times(problem, guess):
    ms = problem.transcription
    solver = ms.solver()
    y0 = guess / ms.nominal
    _, functions, _, _, _ = ms.nlp_problem()
    lam = np.ones(solver.n_g)
    model_parameter = ms.model_parameter
    return {"g+jac_g": best_of(lambda: functions["jac_g"](y0, model_parameter)),
            "hess_lag": best_of(lambda: functions["hess_lag"](y0, model_parameter, 1.0, lam))}


def quasistatic_design(args, config, spec):
    """The quasistatic cobra of these sizes from ``--quasistatic`` (default the shipped one), re-converged."""
    from gkflight.cases.studies.cobra import SHIPPED_SOLUTION, load_warm_start
    qs = build_cobra(build_aircraft(config, aero="quasistatic", h=spec.h), spec)
    loaded = load_warm_start(args.quasistatic or SHIPPED_SOLUTION, qs)
    if loaded is None:
        print("quasistatic solution of other sizes: solving the quasistatic cobra from the trim rollout")
        qs_solution = qs.solve(max_iter=args.max_iter)
    else:
        qs_solution = qs.solve(loaded[0], lam_x=loaded[1], lam_g=loaded[2], warm_start=loaded[2] is not None,
                               max_iter=args.max_iter)
    print(f"quasistatic design: {qs_solution.nlp.message}")
    return qs_solution


def gk_phase(args, config, spec, label, start_from, quasi_newton_iter, save=None):
    """One GK solve, timed: build (aircraft, kernels and their compilation, solver set-up), the
    start (``start_from(problem) -> w``), one evaluation of each derivative, solve_two_phase (or the
    homotopy) with ``quasi_newton_iter`` quasi-Newton iterations first; returns (problem, solution,
    times)."""
    from gkflight.ocp.strategy import solve_homotopy, solve_two_phase
    start = time.perf_counter()
    aircraft = build_aircraft(config, aero="gk", h=spec.h)
    aircraft_s = time.perf_counter() - start
    start = time.perf_counter()
    problem = build_cobra(aircraft, spec, compile_kernels=args.compile, kernel_blocks=kernel_blocks(args),
                          compile_flags=args.compile_flags.split() if args.compile_flags else None)
    kernels_s = time.perf_counter() - start
    ms = problem.transcription
    print(f"[{label}] kernel sizes (SX instructions of one step): {ms.groups[0].kernel_sizes}", flush=True)
    delay_scale = spec.homotopy_scales[0] if args.gk_solver == "homotopy" else 1.0
    guess = start_from(problem, delay_scale)
    duals = {}
    if isinstance(guess, tuple):   # (w, lam_x, lam_g): a primal-dual start
        guess, lam_x, lam_g = guess
        duals = dict(lam_x=lam_x, lam_g=lam_g, warm_start=True)
    start = time.perf_counter()
    ms.scale_constraints(guess / ms.nominal, [delay_scale])
    ms.solver(options=None)
    setup_s = time.perf_counter() - start
    print(f"[{label}] cobra, GK, {aircraft.n_strips} strips: N = {ms.N}, M = {ms.M}, h = {spec.h * 1e3:g} ms, "
          f"{ms.model.n_x} states per step, {ms.n_w} variables, {ms.solver().n_g} constraints")
    print(f"[{label}] build: aircraft {aircraft_s:.1f} s, kernels {kernels_s:.1f} s (of which C compile "
          f"{ms.compile_time_s:.1f} s), NLP/solver set-up {setup_s:.1f} s", flush=True)
    for name, value in evaluation_times(problem, guess).items():
        print(f"[{label}] one evaluation of {name}: {value:.3f} s", flush=True)
    start = time.perf_counter()

    def progress(step):
        print(f"[{label}]   delay scale {step.delay_scale:g}: {step.status}, {step.iterations} iterations, "
              f"{step.solve_time_s:.1f} s, max defect {step.max_defect:.2g}", flush=True)

    def checkpoint(step, solution):   # every solve on disk (a long run can be resumed from it)
        if save:
            from gkflight.cases.studies.cobra import save_solution
            save_solution(Path(save).with_suffix(f".step{len(steps_done)}.npz"), problem, solution)
            steps_done.append(step)
    steps_done = []
    if args.gk_solver == "homotopy":
        solution, steps = solve_homotopy(problem, guess, spec.homotopy_scales, max_iter=args.max_iter,
                                         progress=progress, checkpoint=checkpoint)
    else:   # quasi-Newton, then the exact Hessian, at the real delays
        solution, steps = solve_two_phase(problem, guess, max_iter=args.max_iter, progress=progress,
                                          checkpoint=checkpoint, quasi_newton_iter=quasi_newton_iter,
                                          verbose=args.verbose, **duals)
    wall = time.perf_counter() - start
    iterations = sum(s.iterations for s in steps)
    total = sum(s.solve_time_s for s in steps)
    print(f"[{label}] {args.gk_solver}: {solution.status} in {len(steps)} IPOPT runs "
          f"({', '.join(str(s.iterations) for s in steps)} iterations), solve {total:.1f} s "
          f"({total / max(iterations, 1):.2f} s/iteration)")
    report_solve(f"[{label}] last IPOPT run", solution)
    if solution.success:
        m = design_metrics(problem, solution)
        print(f"[{label}]     objective {solution.objective:.4f}, max pitch {m['max_pitch_deg']:.1f} deg, "
              f"final altitude change {m['final_altitude_change_m']:+.2f} m, final speed {m['final_speed_m_s']:.2f} "
              f"m/s, largest defect {solution.max_defect:.2g}")
    build_s = aircraft_s + kernels_s + setup_s
    print(f"[{label}] total: build {build_s:.1f} s (C compile {ms.compile_time_s:.1f} s) + solve {wall:.1f} s = "
          f"{build_s + wall:.1f} s", flush=True)
    if save and solution.success:
        from gkflight.cases.studies.cobra import save_solution
        print(f"[{label}] saved {save_solution(save, problem, solution)}")
    return problem, solution, {"build_s": build_s, "compile_s": ms.compile_time_s, "solve_s": wall,
                               "iterations": iterations}


def design_start(states, parameters, source=None, solution=None):
    """Start from a design (``source``, ``solution``: also its multipliers, ``duals_from_design``)."""
    from gkflight.ocp.warm_start import duals_from_design, guess_from_design

    def start_from(problem, delay_scale):
        start = time.perf_counter()
        guess = guess_from_design(problem, states, parameters, delay_scale)
        print(f"start: a GK design with {states.shape[1]} states per step, p rolled out on "
              f"{problem.aircraft.n_strips} strips ({time.perf_counter() - start:.1f} s)"
              + ("; its multipliers carried over" if solution is not None else ""))
        if solution is None:
            return guess
        return (guess, *duals_from_design(problem, guess, source, solution, delay_scale))
    return start_from


def gk_main(args, config, spec):
    """The GK cobra: from the quasistatic solution (``solve_two_phase``), from a GK design
    (``--design``: exact Hessian only), or the strip continuation (``--continuation``)."""
    from gkflight.ocp.warm_start import guess_from_quasistatic
    from gkflight.ocp.strategy import GK_QUASI_NEWTON_ITER
    wall = time.perf_counter()
    if args.design:
        with np.load(args.design) as data:
            states, w = data["states"], data["w"]
        qn = 0 if args.quasi_newton_iter is None else args.quasi_newton_iter
        gk_phase(args, config, spec, "design", design_start(states, w[states.size:]), qn, args.save)
        return
    coarse = config if not args.continuation else config.with_strips(*(int(v) for v in args.continuation.split(",")))
    start = time.perf_counter()
    qs_solution = quasistatic_design(args, coarse, spec)
    qs_s = time.perf_counter() - start
    print(f"[quasistatic] {qs_s:.1f} s (build and re-convergence)", flush=True)
    qn = GK_QUASI_NEWTON_ITER if args.quasi_newton_iter is None else args.quasi_newton_iter
    save = args.save if not args.continuation or not args.save else str(Path(args.save).with_suffix(".coarse.npz"))
    coarse_problem, solution, first = gk_phase(args, coarse, spec, "GK " + ("coarse" if args.continuation else "cold"),
                                  lambda problem, delay_scale: guess_from_quasistatic(problem, qs_solution.states,
                                                                                qs_solution.control_coefficients), qn, save)
    if not args.continuation:
        return
    if not solution.success:
        print(f"[GK coarse] not converged ({solution.status}); the full problem starts from its last iterate")
    start_from = design_start(solution.states, solution.control_coefficients, *((coarse_problem, solution)
                                                                        if solution.success and not args.primal_only
                                                                        else ()))
    _, _, second = gk_phase(args, config, spec, "GK full", start_from, 0, args.save)
    compile_s = first["compile_s"] + second["compile_s"]
    total = time.perf_counter() - wall
    print(f"strip continuation, all phases: {total:.1f} s wall = quasistatic {qs_s:.1f} s + coarse GK "
          f"{first['build_s'] + first['solve_s']:.1f} s + full GK {second['build_s'] + second['solve_s']:.1f} s; "
          f"C compile {compile_s:.1f} s, everything else {total - compile_s:.1f} s; iterations "
          f"{first['iterations']} coarse + {second['iterations']} full", flush=True)


def kernel_blocks(args):
    return args.kernel_blocks if args.kernel_blocks == "auto" else int(args.kernel_blocks)


def report_solve(label, solution):
    stats = solution.nlp.stats
    iterations = max(solution.iterations, 1)
    print(f"{label}: {solution.status}, {solution.iterations} iterations, {solution.solve_time_s:.1f} s "
          f"({solution.solve_time_s / iterations:.2f} s/iteration), max defect {solution.max_defect:.2g}")
    parts = {key[len("t_wall_"):]: value for key, value in stats.items()
             if key.startswith("t_wall_nlp_") and isinstance(value, float)}
    functions = sum(parts.values())
    for name, value in sorted(parts.items(), key=lambda kv: -kv[1]):
        print(f"    {name:12s} {value:7.2f} s ({value / iterations:.3f} s/iteration)")
    print(f"    linear solver + IPOPT {solution.solve_time_s - functions:7.2f} s "
          f"({(solution.solve_time_s - functions) / iterations:.3f} s/iteration)")


def multistart_main(args, config, spec):
    """Every start of ``default_starts`` on the quasistatic cobra: each optimum, and the best."""
    from gkflight.cases.studies.cobra import SHIPPED_SOLUTION
    from gkflight.ocp.multistart import CobraBuild, default_starts, multistart, write_optima
    from gkflight.ocp.strategy import Strategy, start_from_file
    start = time.perf_counter()
    problem = build_cobra(build_aircraft(config, aero="quasistatic", h=spec.h), spec)
    ms = problem.transcription
    print(f"cobra, quasistatic, {problem.aircraft.n_strips} strips: N = {ms.N}, M = {ms.M}, h = {spec.h * 1e3:g} ms, "
          f"{ms.n_w} variables; build {time.perf_counter() - start:.1f} s", flush=True)
    starts = default_starts(previous=SHIPPED_SOLUTION if start_from_file(SHIPPED_SOLUTION, problem) else None,
                            seeds=tuple(int(s) for s in args.seeds.split(",") if s))

    def show(o):
        print(f"  {o.start}: {o.status}, objective {o.objective:.6g}, {o.iterations} iterations, solve "
              f"{o.solve_time_s:.1f} s, wall {o.wall_time_s:.1f} s, largest defect {o.max_defect:.2g}, "
              f"max violation {o.max_violation:.2g}", flush=True)
    executor = None
    if args.workers:
        from gkflight.cases.campaigns.engine import make_executor
        executor = make_executor(args.workers)
        problem = CobraBuild(str(DEFAULT_AIRCRAFT), tuple(int(v) for v in args.strips.split(",")), "quasistatic", spec)
    try:
        result = multistart(problem, starts, Strategy(max_iter=args.max_iter), executor=executor, progress=show)
    finally:
        if executor is not None:
            executor.close()
    if executor is not None:
        for optimum in result.optima:
            show(optimum)
    best = result.best_optimum
    print(f"best: {'none converged' if best is None else f'{best.start}, objective {best.objective:.6g}'}; "
          f"multistart wall {result.wall_time_s:.1f} s", flush=True)
    if args.save:
        path = write_optima(Path(args.save).with_suffix(".json"), result, problem)
        print(f"saved {path} and {path.with_suffix('.npz')}")


# ----------------------------------------------------------------------------------------
# --compare and --kernels: today's path and the faster one side by side, in one run
# ----------------------------------------------------------------------------------------
@contextmanager
def kernel_options(today: bool, threads: int):
    """Kernels built inside the block as today's (no merged subexpressions) or the new ones, the
    derivative maps on ``threads`` threads."""
    from gkflight.ocp import kernels
    saved, env = kernels.SX_OPTIONS, os.environ.get("GKFLIGHT_KERNEL_THREADS")
    kernels.SX_OPTIONS = {} if today else saved
    os.environ["GKFLIGHT_KERNEL_THREADS"] = str(threads)
    try:
        yield
    finally:
        kernels.SX_OPTIONS = saved
        if env is None:
            os.environ.pop("GKFLIGHT_KERNEL_THREADS")
        else:
            os.environ["GKFLIGHT_KERNEL_THREADS"] = env


def compare_main(args, config, spec):
    """The quasistatic cobra cold from the trim rollout by the default strategy (quasi-Newton then
    exact Hessian, merged kernels): the path before (every strip's flow computed in symmetric
    flight) against today's (the mirror images' flows reflected, ``Aircraft.symmetric``), on one
    thread and on every usable CPU, and (``--compile``) on the compiled whole kernels (the library's
    choice for quasistatic kernels, ``kernel_blocks_for``); each build and solve timed in this run."""
    from gkflight.dynamics.compiled import available_cpus
    from gkflight.ocp.strategy import Start, Strategy, solve_from_start
    paths = [("before: two-phase, merged kernels, every strip's flow computed, 1 thread", True, 1, Strategy(), False),
             ("new: two-phase, merged kernels, mirror images reflected, 1 thread", False, 1, Strategy(), False)]
    if available_cpus() > 1:
        paths.append((f"new: two-phase, merged kernels, mirror images reflected, {available_cpus()} threads", False,
                      available_cpus(), Strategy(), False))
    if args.compile:
        paths.append(("new: two-phase, compiled whole kernels (once per aircraft and h, then cached), 1 thread",
                      False, 1, Strategy(), True))
    print(f"cobra, quasistatic, {config.strip_count} strips, N = {spec.n_intervals} x M = {spec.steps_per_interval}, "
          f"h = {spec.h * 1e3:g} ms, from the trim rollout; usable CPUs {available_cpus()}", flush=True)
    for label, before, threads, strategy, compiled in paths:
        start = clock()
        with kernel_options(False, threads), images_computed(before):
            problem = build_cobra(build_aircraft(config, aero="quasistatic", h=spec.h), spec,
                                  compile_kernels=compiled, kernel_blocks=kernel_blocks_for("quasistatic", compiled))
        problem.transcription.solver()
        sizes = problem.transcription.groups[0].kernel_sizes
        print(f"[{label}] build {since(start)}; Hessian kernel {sum(sizes['hessian_blocks'])} instructions a step "
              f"in {len(sizes['hessian_blocks'])} block(s), C compile {problem.transcription.compile_time_s:.1f} s",
              flush=True)
        start = clock()
        outcome = solve_from_start(problem, Start(), strategy)
        solution = outcome.solution
        runs = ", ".join(f"{p.iterations}" for p in outcome.phases) or str(outcome.iterations)
        print(f"[{label}] solve {since(start)}: {solution.status}, objective {solution.objective:.6g}, "
              f"iterations {runs} + polish {outcome.polish_iterations}, largest defect {solution.max_defect:.2g}",
              flush=True)


def kernels_main(args, config, spec):
    """The derivative kernels of ``--aero`` at ``--strips``: today's and the new ones (unsplit:
    merged), their size and one evaluation of jac_g / hess_lag uncompiled (1 and 2 threads; not with
    ``--compiled-only``), and compiled split at each of ``--flags-list`` in an empty cache
    (compile wall and compiler CPU, evaluation on 1 and 2 threads)."""
    import tempfile
    aircraft = build_aircraft(config, aero=args.aero, h=spec.h)
    print(f"cobra kernels, {args.aero}, {aircraft.n_strips} strips, N = {spec.n_intervals} x M = "
          f"{spec.steps_per_interval}", flush=True)
    cases = [] if args.compiled_only else [("today", True, 1, None), ("new (merged)", False, 1, None),
                                           ("new (merged), 2 threads", False, 2, None)]
    for flags in (f for f in args.flags_list.split(",") if f):
        cases += [(f"today, split, {flags}", True, 1, flags), (f"new, split, {flags}", False, 1, flags),
                  (f"new, split, {flags}, 2 threads", False, 2, flags)]
    saved = os.environ.get("GKFLIGHT_CACHE")
    with tempfile.TemporaryDirectory() as root:
        for label, today, threads, flags in cases:
            # an empty cache per kernel set and flags: the 2-thread case loads the 1-thread library
            os.environ["GKFLIGHT_CACHE"] = os.path.join(root, f"{today}{flags}")
            start = clock()
            with kernel_options(today, threads):
                problem = build_cobra(aircraft, spec, compile_kernels=flags is not None,
                                      kernel_blocks="auto" if flags is not None else 1,
                                      compile_flags=flags.split() if flags else None)
            built = since(start)
            ms = problem.transcription
            sizes = ms.groups[0].kernel_sizes
            times = evaluation_cpu_times(problem, problem.initial_guess())
            print(f"[{label}] Hessian {sum(sizes['hessian_blocks'])} / Jacobian {sum(sizes['jacobian_blocks'])} "
                  f"instructions a step ({len(sizes['hessian_blocks'])} + {len(sizes['jacobian_blocks'])} blocks); "
                  f"build {built} (C compile {ms.compile_time_s:.1f} s); one evaluation (wall / CPU): g+jac_g "
                  + " s, hess_lag ".join(f"{w:.3f} / {c:.3f}" for w, c in times.values()) + " s", flush=True)
    if saved is None:
        os.environ.pop("GKFLIGHT_CACHE")
    else:
        os.environ["GKFLIGHT_CACHE"] = saved


def layouts_main(args, config, spec):
    """The GK cobra with every p carried and with one of each mirror pair, side by side (module docstring)."""
    aircraft = build_aircraft(config, aero="gk", h=spec.h)
    print(f"cobra carried layouts, gk, {aircraft.n_strips} strips, N = {spec.n_intervals} x M = "
          f"{spec.steps_per_interval}", flush=True)
    for compiled in (False, True) if args.compile else (False,):
        for mirror in (False, True):
            label = ("one p of each mirror pair" if mirror else "every p") + (", compiled split" if compiled else "")
            start = clock()
            problem = build_cobra(aircraft, spec, compile_kernels=compiled, kernel_blocks="auto" if compiled else 1,
                                  mirror=mirror)
            built = since(start)
            ms = problem.transcription
            sizes = ms.groups[0].kernel_sizes
            times = evaluation_cpu_times(problem, problem.initial_guess())
            print(f"[{label}] {ms.model.n_x} states a node, {ms.n_w} variables; Hessian "
                  f"{sum(sizes['hessian_blocks'])} / Jacobian {sum(sizes['jacobian_blocks'])} instructions a step; "
                  f"build {built}; one evaluation (wall / CPU): g+jac_g "
                  + " s, hess_lag ".join(f"{w:.4f} / {c:.4f}" for w, c in times.values()) + " s", flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strips", default="15,6,4", help="wing (per side), tail, fin strips; default 15,6,4 (40)")
    parser.add_argument("--h-ms", type=float, default=10.0)
    parser.add_argument("--steps-per-interval", type=int, default=10)
    parser.add_argument("--max-iter", type=int, default=500)
    parser.add_argument("--nested", action="store_true")
    parser.add_argument("--no-scaling", action="store_true")
    parser.add_argument("--compile", action="store_true")
    parser.add_argument("--warm", action="store_true")
    parser.add_argument("--fatrop", action="store_true")
    parser.add_argument("--aero", choices=("quasistatic", "gk"), default="quasistatic")
    parser.add_argument("--quasistatic", default=None, help="--aero gk: quasistatic solution.npz to start from")
    parser.add_argument("--scales", default=None, help="--aero gk: delay scales of the homotopy, e.g. 0.01,0.1,1")
    parser.add_argument("--save", default=None, help="--aero gk: write the converged GK solution.npz here")
    parser.add_argument("--gk-solver", choices=("two-phase", "homotopy"), default="two-phase",
                        help="--aero gk: quasi-Newton then exact Hessian at the real delays, or the delay homotopy")
    parser.add_argument("--design", default=None, help="--aero gk: start from this GK design (solution.npz, any strips)")
    parser.add_argument("--kernel-blocks", default="1",
                        help="derivative kernels split into this many blocks each, or auto (small C functions)")
    parser.add_argument("--compile-flags", default=None, help='gcc flags of the kernels, e.g. "-O1"')
    parser.add_argument("--quasi-newton-iter", type=int, default=None,
                        help="--aero gk: quasi-Newton iterations (default: the library's; 0 with --design)")
    parser.add_argument("--verbose", action="store_true", help="IPOPT's iteration log")
    parser.add_argument("--primal-only", action="store_true",
                        help="--continuation: start the full problem from the coarse design's primal only "
                             "(default: its multipliers too, duals_from_design)")
    parser.add_argument("--continuation", default=None, metavar="STRIPS",
                        help="--aero gk: the strip continuation: quasistatic -> GK at these strips (e.g. 4,2,2) by "
                             "solve_two_phase -> GK at --strips from that design (exact Hessian)")
    parser.add_argument("--multistart", action="store_true",
                        help="the quasistatic cobra from every named start (gkflight.ocp.multistart)")
    parser.add_argument("--seeds", default="0,1", help="--multistart: seeds of the perturbed rollouts")
    parser.add_argument("--workers", type=int, default=0, help="--multistart: Dask workers (0: serially)")
    parser.add_argument("--compare", action="store_true",
                        help="quasistatic, from the trim rollout: today's path and the new ones side by side")
    parser.add_argument("--kernels", action="store_true",
                        help="the derivative kernels: sizes, evaluations, compile flags (--flags-list)")
    parser.add_argument("--flags-list", default="-O0,-O1", help="--kernels: comma-separated gcc flags to compile at")
    parser.add_argument("--compiled-only", action="store_true", help="--kernels: the compiled kernels only")
    parser.add_argument("--finish", choices=("passing", "trim"), default="passing",
                        help="the cobra's finish: the seed's passing one (default) or a trim of the step in the "
                             "shipped designs' speed band")
    parser.add_argument("--induced", default=None, metavar="LIST",
                        help="the induced-flow models side by side, e.g. none,unsteady-lifting-line")
    parser.add_argument("--layouts", action="store_true",
                        help="GK: every p carried and one of each mirror pair side by side (kernel sizes, evaluations)")
    args = parser.parse_args(argv)
    wing, tail, fin = (int(v) for v in args.strips.split(","))
    config = load_aircraft(DEFAULT_AIRCRAFT).with_strips(wing, tail, fin)
    spec = cobra_spec(args)
    for form, run in (("multistart", multistart_main), ("compare", compare_main), ("kernels", kernels_main),
                      ("layouts", layouts_main), ("induced", induced_main)):
        if getattr(args, form):
            return run(args, config, spec)
    if args.aero == "gk":
        return gk_main(args, config, spec)
    start = time.perf_counter()
    aircraft = build_aircraft(config, aero="quasistatic", h=spec.h)
    aircraft_s = time.perf_counter() - start
    start = time.perf_counter()
    problem = build_cobra(aircraft, spec, compile_kernels=args.compile, kernel_blocks=kernel_blocks(args),
                          compile_flags=args.compile_flags.split() if args.compile_flags else None)
    kernels_s = time.perf_counter() - start
    ms = problem.transcription
    guess = problem.initial_guess()
    start = time.perf_counter()
    ms.scale_constraints(guess / ms.nominal) if not args.no_scaling else None
    ms.solver()
    setup_s = time.perf_counter() - start
    print(f"cobra, quasistatic, {aircraft.n_strips} strips: N = {ms.N}, M = {ms.M}, h = {spec.h * 1e3:g} ms, "
          f"{ms.n_w} variables, {ms.solver().n_g} constraints")
    print(f"build: aircraft {aircraft_s:.1f} s, kernels {kernels_s:.1f} s (compile {ms.compile_time_s:.1f} s), "
          f"NLP/solver set-up {setup_s:.1f} s")
    for name, value in evaluation_times(problem, guess).items():
        print(f"one evaluation of {name}: {value:.3f} s")
    solution = problem.solve(guess, max_iter=args.max_iter) if not args.no_scaling else \
        ms.solve(guess, options=None, scale_constraints=False)
    report_solve("IPOPT, residual form" + (", unscaled rows" if args.no_scaling else ""), solution)
    if solution.success:
        m = design_metrics(problem, solution)
        print(f"    max pitch {m['max_pitch_deg']:.1f} deg, final altitude change {m['final_altitude_change_m']:+.2f} m, "
              f"final speed {m['final_speed_m_s']:.2f} m/s")
    if args.warm:
        warm = problem.solve(solution, warm_start=True, max_iter=args.max_iter)
        report_solve("IPOPT, warm start from the solution", warm)
    if args.nested:
        start = time.perf_counter()
        nested = build_cobra(aircraft, spec, form="nested")
        print(f"nested form: {nested.transcription.n_w} variables, kernels built in {time.perf_counter() - start:.1f} s")
        for name, value in evaluation_times(nested, nested.initial_guess()).items():
            print(f"    one evaluation of {name}: {value:.3f} s")
    if args.fatrop:
        try:
            fat = ms.solve(guess, solver="fatrop", options={"fatrop.max_iter": args.max_iter})
            report_solve("fatrop (CasADi derivatives, no structure detection)", fat)
        except RuntimeError as error:
            print(f"fatrop: failed to build/solve: {str(error).splitlines()[0]}")


def cobra_spec(args) -> CobraSpec:
    """The cobra of the command line: step, interval, homotopy scales and finish."""
    extra = {} if args.scales is None else {"homotopy_scales": tuple(float(v) for v in args.scales.split(","))}
    if args.design and args.scales is None:
        extra["homotopy_scales"] = (1.0,)
    if args.finish == "trim":
        from gkflight.cases.studies.cobra import TRIM_SPEED_BAND_M_S
        extra.update(terminal="trim", trim_speed_band_m_s=TRIM_SPEED_BAND_M_S)
    return CobraSpec(h=args.h_ms * 1e-3, steps_per_interval=args.steps_per_interval, **extra)


def section(argv) -> str:
    """The RESULTS.md section of this command line: one per form of the benchmark."""
    if "--multistart" in argv:
        return "bench_cobra.py --multistart" + (" --finish trim" if "trim" in argv else "")
    if "--compare" in argv:
        return "bench_cobra.py --compare" + (" --finish trim" if "trim" in argv else "")
    if "--induced" in argv:
        strips = next((b for a, b in zip(argv, argv[1:]) if a == "--strips"), "15,6,4")
        aero = "gk" if "gk" in argv else "quasistatic"
        return f"bench_cobra.py --induced --aero {aero} --strips {strips}" + (" --compile" if "--compile" in argv else "")
    if "--layouts" in argv:
        strips = next((b for a, b in zip(argv, argv[1:]) if a == "--strips"), "15,6,4")
        return f"bench_cobra.py --layouts --strips {strips}"
    if "--kernels" in argv:
        return "bench_cobra.py --kernels" + (" --aero gk" if "gk" in argv else "")
    if "--continuation" in argv:
        return "bench_cobra.py --aero gk --continuation"
    if "--aero=gk" in argv or any(a == "--aero" and b == "gk" for a, b in zip(argv, argv[1:])):
        return "bench_cobra.py --aero gk"
    return "bench_cobra.py"


if __name__ == "__main__":
    with recorded(section(sys.argv[1:])):
        main()
