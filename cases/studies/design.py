"""Study ``gkflight design``: design the manoeuvre of a spec file by multiple shooting (docs/manoeuvres.md).

    gkflight design SPEC.toml --out DIR [--aero quasistatic|gk] [--aircraft FILE] [--strips W T F]
                    [--workers N] [--starts all|rollout|warm] [--warm-start FILE] [--max-iter N]
                    [--compile-kernels auto|yes|no] [--quasistatic-warm-start FILE] [--gk-starts N]

Builds the NLP of the spec (:func:`gkflight.ocp.design.build_design`), solves it from every
start of the multistart (:func:`gkflight.ocp.multistart.multistart`, ``default_starts``: the trim
rollout by the exact Hessian and by quasi-Newton phases of several lengths, perturbed rollouts,
``--warm-start`` a previous design, e.g. one on fewer strips: a quasistatic state does not
depend on the strips; ``--starts rollout``: the trim rollout (and the warm start), ``warm``: the
warm start alone) on the Dask
engine with ``--workers N`` or serially, keeps the best converged optimum, and evaluates it
(``ocp/evaluation.py``): the replay at the OCP's step, the 1 ms flight on the full aircraft from
its own trim, every event checked on both (``ocp/design_checks.py``), the path loads along the
design.  ``--aero gk`` (without ``--warm-start``, a GK design of the same sizes): the quasistatic
design first (the multistart of ``--starts``, with ``--quasistatic-warm-start``), then the GK
design from each of its ``--gk-starts`` best distinct optima by the library's strategy
(:func:`gkflight.ocp.multistart.gk_multistart`, :func:`gkflight.ocp.strategy.solve_gk_design`: on
more than 4 + 2 + 2 strips the strip continuation, two phases on those strips, then the exact
Hessian on the design aircraft), the best kept; the summary's ``optima`` are those paths,
``gk_phases`` the best one's IPOPT runs and ``quasistatic_design`` the quasistatic multistart.  Writes the cobra study's design files: ``solution.npz`` (primal and dual),
``schedule.csv`` (flown exactly by ``gkflight simulate --schedule``), ``trajectory.npz``,
``trajectory_1ms.npz``, ``side_view.png``, ``design.png`` (``design_plots.plot_design``: ground
track, altitude, heading and track, angles, each wing's joints, the surfaces, with the events)
and ``summary.json`` with ``optima`` (every start:
objective, status, start).  A spec with a ``[tracker]`` is also flown closed loop at 1 ms
(ocp/design_tracking.py): ``tracked_1ms`` in the summary (its events, its hold),
``gains_1ms.npz`` (``gkflight simulate --track`` flies it) and ``trajectory_tracked_1ms.npz``.
Solver logs go to the run folder's ``solver.log`` (not with
``--quiet``; the Dask workers' runs keep no log).  No converged start: ``summary.json`` says so (``converged`` false, the optima) and the study exits 1.
Python: :func:`run_design`.
"""
from __future__ import annotations

import time
from contextlib import nullcontext
from dataclasses import dataclass, replace
from pathlib import Path

from gkflight.cases.studies.arguments import count
from gkflight.cases.studies.run_folder import folder_solver_log, moved, output_folder, save_figure, use_headless_backend, write_json
from gkflight.ocp.kernels import kernel_blocks_for
from gkflight.ocp.strategy import COMPILE_ABOVE_STRIPS, CONTINUATION_STRIPS

__all__ = ["ARGUMENT_FLAGS", "COMMAND", "HELP", "STARTS", "DesignResult",
           "add_arguments", "run", "run_design"]

COMMAND = "design"
HELP = "design the manoeuvre of a spec file (TOML) by multiple shooting from a multistart (IPOPT)"
#: ``--starts``: the multistart's default starts, the trim rollout alone (exact Hessian; with the
#: warm start if given), or the warm start alone
STARTS = ("all", "rollout", "warm")
#: ``--aero gk`` from the quasistatic design: GK paths from this many of its best distinct optima
GK_STARTS = 3
#: the library's errors name Python arguments; the CLI shows this study's flags
ARGUMENT_FLAGS = (("starts='warm' needs a warm_start file", "--starts warm needs --warm-start FILE"),
                  ("strip_chain needs a warm_start file", "--strip-chain needs --warm-start FILE"))


@dataclass(frozen=True)
class DesignResult:
    summary: dict
    files: dict
    problem: object
    solution: object
    evaluation: object
    multistart: object


def add_arguments(parser) -> None:
    parser.add_argument("spec", help="the manoeuvre spec file (TOML, docs/manoeuvres.md)")
    parser.add_argument("--aircraft", default=None, help="aircraft case file (TOML); default cases/aircraft/default.toml")
    parser.add_argument("--aero", choices=("quasistatic", "gk"), default="quasistatic", help="aerodynamic model")
    parser.add_argument("--strips", type=int, nargs=3, default=None, metavar=("WING", "TAIL", "FIN"),
                        help="design on these strip counts (wing per side, tail, fin); the 1 ms flight is on the "
                             "aircraft's own (default: the aircraft's own)")
    parser.add_argument("--workers", type=int, default=0, help="Dask workers of the multistart (0: serially, default)")
    parser.add_argument("--starts", choices=STARTS, default="all",
                        help="all: the multistart's named starts (default); rollout: the trim rollout (and "
                             "--warm-start); warm: --warm-start alone")
    parser.add_argument("--warm-start", default=None, help="solution.npz of an earlier design of this spec: one more start")
    parser.add_argument("--quasistatic-warm-start", default=None,
                        help="--aero gk: solution.npz of a quasistatic design of this spec to start the quasistatic "
                             "design from (with --starts warm: that design alone)")
    parser.add_argument("--strip-chain", type=_strip_triple, nargs="+", default=None, metavar="W,T,F",
                        help="with --warm-start a GK design of other strips: solve on these strip counts in turn "
                             "(each from the last one's design and multipliers), then on the design aircraft")
    parser.add_argument("--gk-starts", type=count(1), default=GK_STARTS,
                        help="--aero gk from the quasistatic design: GK paths from this many of its best distinct "
                             f"optima (default {GK_STARTS})")
    parser.add_argument("--max-iter", type=int, default=500, help="IPOPT iteration limit per solve, default 500")
    parser.add_argument("--compile-kernels", choices=("auto", "yes", "no"), default="auto",
                        help="C-compile the derivative kernels (cached); auto: GK on more than %d strips"
                             % COMPILE_ABOVE_STRIPS)


def _strip_triple(text: str) -> tuple:
    import argparse
    try:
        strips = tuple(int(v) for v in text.split(","))
    except ValueError:
        strips = ()
    if len(strips) != 3 or min(strips) < 1:
        raise argparse.ArgumentTypeError(f"expected WING,TAIL,FIN strip counts (positive integers), got {text!r}")
    return strips


def _starts(starts: str, warm_start):
    from gkflight.ocp.multistart import NamedStart, default_starts
    if starts == "all":
        return default_starts(previous=warm_start)
    if starts == "warm" and not warm_start:
        raise ValueError("starts='warm' needs a warm_start file")
    named = () if starts == "warm" else (NamedStart("trim rollout, exact Hessian"),)
    return named + ((NamedStart(f"previous design {Path(warm_start).name}", "file", path=str(warm_start)),)
                    if warm_start else ())


def _solve(problem, builder, starts, max_iter, workers, quiet, log_dir=None):
    """The multistart (on Dask with ``workers``), progress lines unless ``quiet``."""
    from gkflight.ocp.multistart import multistart
    from gkflight.ocp.strategy import Strategy

    def show(o):
        print(f"  {o.start}: {o.status}, objective {o.objective:.6g}, {o.iterations} iterations, "
              f"{o.wall_time_s:.1f} s", flush=True)
    strategy = Strategy(max_iter=max_iter, verbose=not quiet)   # IPOPT's log: the run folder's solver.log
    if not workers:
        return multistart(problem, starts, strategy, progress=None if quiet else show)
    from gkflight.cases.campaigns.engine import make_executor
    executor = make_executor(workers)
    try:
        # a worker process is outside the run folder's solver log: each start logs to its own file there
        result = multistart(builder, starts, Strategy(max_iter=max_iter), executor=executor, log_dir=log_dir)
    finally:
        executor.close()
    if not quiet:
        for optimum in result.optima:
            show(optimum)
    return result


def _solve_gk(problem, quasistatic, max_iter, quiet, continuation_strips=CONTINUATION_STRIPS, gk_starts=GK_STARTS):
    """(MultistartResult, the best path's SolveOutcome or the first's) of the GK design from the
    ``gk_starts`` best distinct optima of the quasistatic multistart ``quasistatic``
    (:func:`gkflight.ocp.multistart.gk_multistart`: each by the library's strategy, two phases on
    the continuation strips, then the exact Hessian on the design aircraft)."""
    from gkflight.ocp.multistart import gk_multistart
    from gkflight.ocp.strategy import Strategy, gk_start_description
    strategy = Strategy(max_iter=max_iter, continuation_strips=continuation_strips, verbose=not quiet)
    if not quiet:
        print(f"design: GK from the {gk_starts} best quasistatic optima ({gk_start_description(problem, strategy)})",
              flush=True)
    show = None if quiet else (lambda o: print(f"  GK path from the {o.start.split(';')[0]}: {o.status}, objective "
                                               f"{o.objective:.6g}, {o.iterations} iterations, {o.wall_time_s:.0f} s",
                                               flush=True))
    result, outcomes = gk_multistart(problem, quasistatic, strategy, gk_starts, show, _phase_progress(quiet, "GK"))
    return result, outcomes[result.best or 0]


def _solve_chain(problem, warm_start, chain, max_iter, quiet):
    """The design from a design file of other strips through the strip chain ``chain``
    (:func:`gkflight.ocp.strip_chain.solve_strip_chain`), as a one-start MultistartResult."""
    from gkflight.ocp.strategy import Strategy, saved_strips
    from gkflight.ocp.strip_chain import carried_design, solve_strip_chain
    began = time.perf_counter()
    design = carried_design(warm_start, problem)
    if design is None:
        raise ValueError(f"{warm_start}: --strip-chain needs a design of other strips with its multipliers "
                         f"(of this spec, N, M and channels)")
    description = f"{warm_start} (designed on {list(saved_strips(warm_start))} strips)"
    if not quiet:
        print(f"design: from {description}, through {[list(s) for s in chain]}", flush=True)
    outcome = solve_strip_chain(problem, design, chain, Strategy(max_iter=max_iter, verbose=not quiet),
                                _phase_progress(quiet, "stage"), description)
    return _one_path(problem, outcome, time.perf_counter() - began), outcome


def _phase_progress(quiet, label):
    return None if quiet else (lambda step: print(f"  {label}: {step.status}, {step.iterations} iterations, "
                                                  f"{step.solve_time_s:.1f} s", flush=True))


def _one_path(problem, outcome, wall):
    """A strategy's outcome as a one-start MultistartResult (converged: on ``problem`` itself)."""
    import math
    from gkflight.ocp.multistart import MultistartResult, Optimum
    solution = outcome.solution
    converged = solution.status == "Solve_Succeeded" and outcome.problem is problem
    objective = float(solution.objective) if math.isfinite(solution.objective) else math.nan
    optimum = Optimum(outcome.start, solution.status, converged, objective,
                      outcome.iterations + outcome.polish_iterations, outcome.solve_time_s + outcome.polish_time_s,
                      wall, float(solution.max_defect), float(solution.nlp.max_violation), solution.nlp.most_violated)
    return MultistartResult((optimum,), 0 if converged else None, solution if converged else None, wall)


def _gk_numbers(quasistatic_summary: dict, outcome) -> dict:
    """summary.json's record of the GK path: its IPOPT runs and the quasistatic design it started from."""
    keys = ("design_strips", "optima", "best_start", "best_objective", "wall_time_s", "build_s", "objective",
            "solver_status")
    return {"gk_phases": [phase.as_dict() for phase in outcome.phases],
            "quasistatic_design": {k: quasistatic_summary[k] for k in keys if k in quasistatic_summary}}


def _checks(problem, solution, evaluation) -> dict:
    """Events on the OCP's trajectory and on the 1 ms flight, the path loads, the design's
    actuator energy and per-joint peaks at the OCP's step, the trimmed finish."""
    from gkflight.ocp.design_checks import event_checks, path_checks
    from gkflight.ocp.evaluation import actuator_numbers, trim_finish_numbers
    spec = problem.spec
    X = problem.full_states(solution.states)
    out = {"events": event_checks(spec, X, spec.h, problem.event_steps, spec.h), "path": path_checks(problem, solution),
           **actuator_numbers(evaluation.trajectory, problem.aircraft)}     # the design's own, at the OCP's step
    fine = evaluation.trajectory_1ms
    if fine is not None and fine.steps:
        out["events_1ms"] = event_checks(spec, fine.states, 1e-3, problem.event_steps, spec.h)
        out["events_met_1ms"] = all(e["met"] for e in out["events_1ms"]) and not evaluation.failure_1ms
    if spec.terminal.kind == "trim":
        out["trim_finish"] = trim_finish_numbers(problem, solution)
    return out


def _fly_tracked(problem, solution, evaluation):
    """The design flown closed loop at 1 ms by its spec's ``[tracker]`` (ocp/design_tracking.py), or
    the reason it is not: a design on other strips than the flown aircraft's, or no 1 ms flight."""
    from gkflight.ocp.design_tracking import design_tracking_reference, fly_tracked
    spec, fine = problem.spec, evaluation.aircraft_1ms
    if fine is None:
        return "not flown: no 1 ms flight"
    if fine.state_layout.names != problem.aircraft.state_layout.names:
        return "not flown: the design's aircraft has other strips than the flown one"
    reference = design_tracking_reference(fine, problem.full_states(solution.states), solution.controls, spec.h,
                                          problem.transcription.M, spec.tracker.reference, source=f"{spec.name} design")
    return fly_tracked(fine, reference, spec.hold_s, spec.tracker.tracking_weights(), spec.h)


def _tracked_numbers(problem, tracked) -> dict:
    """The closed-loop 1 ms flight's events, its tracking numbers and its hold."""
    from gkflight.cases.studies.tracking_plots import tracking_metrics
    from gkflight.ocp.design_checks import event_checks
    spec = problem.spec
    if isinstance(tracked, str):
        return {"tracked_1ms": {"failed": tracked}}
    metrics = tracking_metrics(tracked.trajectory, tracked.controller, spec.horizon_s)
    events = event_checks(spec, tracked.trajectory.states, 1e-3, problem.event_steps, spec.h)
    return {"tracked_1ms": {"reference": spec.tracker.reference, "weights": tracked.gains.weights.as_dict(),
                            "controller_period_s": tracked.gains.period_s, "hold_s": spec.hold_s,
                            "failed": tracked.failure, "events": events,
                            "events_met": all(e["met"] for e in events) and not tracked.failure,
                            **{k: v for k, v in metrics.items() if k not in ("error_steps", "pitch_error_deg",
                                                                             "saturated_s")}}}


def _write(out, problem, solution, evaluation, summary, tracked=None) -> dict:
    """The run folder's files; ``tracked``: the closed-loop TrackedFlight (None: not flown)."""
    from gkflight.cases.studies.design_plots import plot_design
    from gkflight.cases.studies.flight_plots import plot_side_view
    from gkflight.ocp.strategy import save_solution
    ms = problem.transcription
    files = {"solution": save_solution(out / "solution.npz", problem, solution),
             "trajectory": evaluation.trajectory.save_npz(out / "trajectory.npz"),
             "schedule": evaluation.schedule.save_csv(out / "schedule.csv", description=(
                 f"{problem.spec.name} designed by gkflight design ({problem.aircraft.aero}, h = {ms.h * 1e3:g} ms, "
                 f"N = {ms.N}, M = {ms.M}); {solution.status}"))}
    if evaluation.trajectory_1ms is not None:
        files["trajectory_1ms"] = evaluation.trajectory_1ms.save_npz(out / "trajectory_1ms.npz")
    if tracked is not None:
        files["gains_1ms"] = tracked.gains.save_npz(out / "gains_1ms.npz")
        files["trajectory_tracked_1ms"] = tracked.trajectory.save_npz(out / "trajectory_tracked_1ms.npz")
    use_headless_backend()
    files["side_view"] = save_figure(plot_side_view(evaluation.trajectory, problem.aircraft, 10), out / "side_view.png")
    files["design"] = save_figure(plot_design(evaluation.trajectory, evaluation.trajectory_1ms, problem.aircraft,
                                              problem.spec, tracked=None if tracked is None else tracked.trajectory),
                                  out / "design.png")
    files["summary"] = write_json(out / "summary.json", summary)
    return files


def _summary(spec_file, config, problem, result, solution, evaluation, build_s) -> dict:
    from gkflight.ocp.strategy import design_strips_of
    ms = problem.transcription
    summary = {"study": COMMAND, "spec": problem.spec.name, "spec_file": str(spec_file), "aircraft": config.name,
               "aero": problem.aircraft.aero, "induced": problem.aircraft.config.induced,
               "converged": solution is not None and bool(solution.success),
               "design_strips": list(design_strips_of(problem.aircraft.config)),
               "flown_strips": list(design_strips_of(config)), "N": ms.N, "M": ms.M, "h_s": ms.h,
               "variables": ms.n_w, "build_s": build_s, **result.as_dict()}
    if solution is None:
        return summary | {"solver_status": "no start converged"}
    summary |= {"solver_status": solution.status, "objective": solution.objective, "max_defect": solution.max_defect,
                **evaluation.metrics,
                "resimulation_error": {"ocp_h": evaluation.replay_error, "h_1ms": evaluation.error_1ms},
                "resimulation_error_units": {"ocp_h": "max |state difference|", "h_1ms": "max |pitch difference| (deg)"},
                "resimulation_1ms": evaluation.summary_1ms, "resimulation_ocp_h_failed": evaluation.replay_failure}
    return summary | _checks(problem, solution, evaluation)


def run_design(spec_file, out_dir=None, aircraft_file=None, aero="quasistatic", strips=None, workers=0, starts="all",
               warm_start=None, max_iter=500, quiet=True, fly_fine=True, compile_kernels="auto",
               overwrite=False, quasistatic_warm_start=None, continuation_strips=CONTINUATION_STRIPS,
               strip_chain=None, gk_starts=GK_STARTS) -> DesignResult:
    """Design, verify and write the manoeuvre of ``spec_file`` (module docstring).  ``strips``
    (wing per side, tail, fin): design on that aircraft, fly at 1 ms on the full one.  GK without
    ``warm_start``: the quasistatic design first (the multistart of ``starts``, with
    ``quasistatic_warm_start``), then the GK design from each of its ``gk_starts`` best distinct
    optima, the best kept (:func:`_solve_gk`; on an aircraft of more strips than
    ``continuation_strips`` through the strip continuation on those).  ``out_dir``
    (None: nothing written) follows the output-folder contract; a design without a converged
    start is written (summary.json ``converged`` false) before the RuntimeError.  ``strip_chain``
    (strip triples, possibly none): from ``warm_start``, a design of other strips with its
    multipliers, through those strip counts (:func:`_solve_chain`)."""
    from gkflight.cases.paths import DEFAULT_AIRCRAFT
    from gkflight.dynamics.aircraft import build_aircraft
    from gkflight.dynamics.airframe import load_aircraft
    from gkflight.ocp.design import DesignBuild, build_design
    from gkflight.ocp.evaluation import evaluate_design
    from gkflight.ocp.manoeuvre import ManoeuvreSpec
    spec = ManoeuvreSpec.load(spec_file)
    if strip_chain is not None and warm_start is None:
        raise ValueError("strip_chain needs a warm_start file (a design of other strips)")
    from_quasistatic = aero == "gk" and warm_start is None   # the quasistatic design, then GK from it
    named = () if from_quasistatic or strip_chain is not None else _starts(starts, warm_start)
    aircraft_file = str(DEFAULT_AIRCRAFT if aircraft_file is None else aircraft_file)
    config = load_aircraft(aircraft_file)
    design_config = config if strips is None else config.with_strips(*strips)
    began = time.perf_counter()
    aircraft = build_aircraft(design_config, aero=aero, h=spec.h)
    if compile_kernels == "auto":
        compile_kernels = aero == "gk" and aircraft.n_strips > COMPILE_ABOVE_STRIPS
    problem = build_design(aircraft, spec, compile_kernels=bool(compile_kernels),
                           kernel_blocks=kernel_blocks_for(aero, bool(compile_kernels)))
    build_s = time.perf_counter() - began
    builder = DesignBuild(aircraft_file, str(spec_file), None if strips is None else tuple(strips), aero,
                          bool(compile_kernels))
    folder = nullcontext() if out_dir is None else output_folder(out_dir, COMMAND, overwrite=overwrite)
    with folder as out, folder_solver_log(out):
        ms = problem.transcription
        if not quiet:
            print(f"design {spec.name}: {config.name}, aero={aero}, {aircraft.n_strips} strips, N = {ms.N} x M = "
                  f"{ms.M} steps of {spec.h * 1e3:g} ms, {ms.n_w} variables, "
                  f"{'from the quasistatic design' if from_quasistatic else f'{len(named)} starts'}"
                  f"{f' on {workers} workers' if workers else ''}", flush=True)
        quasistatic = None
        if from_quasistatic:
            quasistatic = run_design(spec_file, None, aircraft_file, "quasistatic", strips, workers, starts,
                                     quasistatic_warm_start, max_iter, quiet, fly_fine=False)
            result, gk_outcome = _solve_gk(problem, quasistatic.multistart, max_iter, quiet, continuation_strips,
                                           gk_starts)
        elif strip_chain is not None:
            result, _ = _solve_chain(problem, warm_start, tuple(map(tuple, strip_chain)), max_iter, quiet)
        else:
            result, gk_outcome = _solve(problem, builder, named, max_iter, workers, quiet, out), None
        solution = result.best_solution
        evaluation = None if solution is None else evaluate_design(problem, solution, config, fly_fine)
        tracked = (_fly_tracked(problem, solution, evaluation) if evaluation is not None and fly_fine
                   and spec.tracker is not None else None)
        summary = _summary(spec_file, config, problem, result, solution, evaluation, build_s)
        if tracked is not None:
            summary |= _tracked_numbers(problem, tracked)
        if quasistatic is not None:
            summary |= _gk_numbers(quasistatic.summary, gk_outcome)
        if out is not None:
            flown = None if tracked is None or isinstance(tracked, str) else tracked     # str: why not flown
            files = (_write(out, problem, solution, evaluation, summary, flown) if solution is not None
                     else {"summary": write_json(out / "summary.json", summary)})
        else:
            files = {}
        if not quiet:
            _report(summary)
        outcome = DesignResult(summary, files, problem, solution, evaluation, result)
        if solution is None:
            raise RuntimeError(f"design {spec.name}: no start converged ({', '.join(sorted({o.status for o in result.optima}))})"
                               + (f"; outputs in {out_dir}" if out is not None else ""))
    return outcome if out is None else replace(outcome, files=moved(outcome.files, out, out_dir))


def _report(summary) -> None:
    if not summary["converged"]:
        print(f"design {summary['spec']}: no start converged")
        return
    print(f"design {summary['spec']}: best {summary['best_start']}, objective {summary['objective']:.6g}; "
          f"re-simulation error {summary['resimulation_error']['ocp_h']:.2g} (OCP h)")
    tracked = summary.get("tracked_1ms", {}).get("events", [])
    for name, checks in (("OCP", summary["events"]), ("1 ms", summary.get("events_1ms", [])),
                         ("1 ms closed loop", tracked)):
        for e in checks:
            values = ", ".join(f"{v:.4g}" for v in e["values"][:3]) + (" ..." if len(e["values"]) > 3 else "")
            verdict = "met" if e["met"] else f"missed by {e['max_violation']:.3g}"
            print(f"  {name}: {e['name']} ({e['quantity']}) {values} in [{e['low']:g}, {e['high']:g}]: {verdict}")


def run(args) -> int:
    run_design(args.spec, out_dir=args.out, aircraft_file=args.aircraft, aero=args.aero, strips=args.strips,
               workers=args.workers, starts=args.starts, warm_start=args.warm_start, max_iter=args.max_iter,
               quiet=args.quiet, compile_kernels={"auto": "auto", "yes": True, "no": False}[args.compile_kernels],
               quasistatic_warm_start=args.quasistatic_warm_start, strip_chain=args.strip_chain,
               gk_starts=args.gk_starts)
    return 0
