"""Study ``gkflight cobra``: design a Pugachev cobra by direct multiple shooting (docs/ocp.md).

    gkflight cobra --out DIR [--aircraft FILE] [--aero quasistatic|gk] [--pitch-target-deg X]
                   [--pitch-time-s T1] [--horizon-s T] [--step-ms H] [--steps-per-interval M]
                   [--warm-start FILE | --fresh] [--max-iter N]
                   [--finish trim|passing] [--trim-speed-band LOW HIGH] [--hold-s S]

Solves the cobra OCP of :mod:`gkflight.ocp.cobra` (IPOPT through ``gkflight.ocp.nlp``),
re-simulates the designed controls at the OCP's step and at 1 ms, and writes
``summary.json``, ``schedule.csv`` (flown exactly by ``gkflight simulate --schedule``),
``trajectory.npz`` (the OCP's trajectory), ``trajectory_1ms.npz``, ``solution.npz`` (primal
and dual, a warm start for another solve), figures (``cobra.png``: pitch, alpha, altitude,
speed, wing angles; ``side_view.png`` with equal axes; ``wingtip_spectrum.png``) and
``replay.html`` (the OCP's trajectory and the 1 ms flight in 3-D, docs/replay.md; the 1 ms flight
in ``replay_1ms.html`` when it is flown on other strips than the design).
The finish is a trim by default (``--finish trim``, :class:`gkflight.ocp.cobra.CobraSpec`
``terminal="trim"``: the last node a trim of the step, level at a speed in the band, wings at the
start trim's and still; the shipped designs have it); ``summary.json`` has ``trim_finish`` and
``hold_1ms`` (the 1 ms flight flown on ``--hold-s`` with the last controls held) and
``trajectory_hold_1ms.npz`` is written.  ``--finish passing``: the cobra of the seed (near the
start trim at the horizon), started from the shipped design without its multipliers.
A failed solve still writes everything, with ``converged: false`` and the most violated
constraint by name, and exits with code 1.  Python: :func:`run_cobra` (load, solve with a
:mod:`gkflight.ocp.strategy`, evaluate with :mod:`gkflight.ocp.evaluation`, write).

``--aero gk``: the GK cobra (GK states in the model).  It starts from the shipped pre-solved GK
design (``cases/cobra/gk_solution.npz``, 12 strips) when its sizes match; otherwise (or ``--fresh``) from the quasistatic design
(itself from the shipped quasistatic solution) by :func:`gkflight.ocp.strategy.solve_two_phase`
(``--gk-solver homotopy``: the delay homotopy), on an aircraft of more than 12 strips through
the strip continuation (``CONTINUATION_STRIPS``: the two phases at 12 strips, then the exact
Hessian from that design and its multipliers); GK designs above 12 strips solve with compiled
split derivative kernels (``--compile-kernels``).  It also flies both designs with both models at
1 ms and writes the comparison (``summary.json`` ``comparison``; ``gk_vs_quasistatic.png`` like
the seed's Fig. 3.9, ``wingtip_alpha_spectrum.png`` like its Fig. 3.10, ``side_views.png``;
``replay_designs.html``: the four flights in 3-D).

An aircraft file with ``induced = "unsteady-lifting-line"`` designs with the circulations in the
state (docs/ocp.md, "The unsteady lifting line") and starts from the shipped lifting-line designs
(``cases/cobra/lifting_line_18/``); a design file of other strips or without circulations starts
it from its rigid-body states and controls with p and the circulations rolled out along them,
without multipliers (``ocp.strategy.start_from_other_design``; ``--finish trim``: quasi-Newton first).
"""
from __future__ import annotations

import time
from contextlib import nullcontext
from dataclasses import dataclass, replace
from pathlib import Path

from gkflight.cases.studies.arguments import Range, positive
from gkflight.cases.studies.run_folder import folder_solver_log, moved, output_folder, save_figure, use_headless_backend, write_json
from gkflight.cases.studies.cobra_plots import (plot_alpha_spectrum, plot_cobra, plot_comparison, plot_side_views,
                                                plot_spectrum)
from gkflight.dynamics.validity import wingtip_strip
from gkflight.ocp.evaluation import compare_designs, compare_gk_with_quasistatic, design_schedule, evaluate_design, \
    fly_designs, fly_with_hold, hold_numbers, trim_finish_numbers
from gkflight.ocp.kernels import kernel_blocks_for
from gkflight.ocp.strategy import (COMPILE_ABOVE_STRIPS, CONTINUATION_STRIPS, Start, Strategy, design_strips_of,
                                   gk_start_description, load_warm_start, save_solution, saved_strips,
                                   solve_from_start, solve_gk_from_quasistatic, start_from_file)

__all__ = ["COMMAND", "FINISHES", "HELP", "SHIPPED_GK_SOLUTION", "SHIPPED_LIFTING_LINE_DIR",
           "SHIPPED_SOLUTION",
           "TRIM_SPEED_BAND_M_S", "CobraResult", "add_arguments", "design_schedule_of",
           "load_warm_start", "quasistatic_design_flown_with_gk", "run", "run_cobra", "save_solution", "shipped_design",
           "saved_strips"]

COMMAND = "cobra"
HELP = "design a Pugachev cobra: direct multiple shooting over the variational step (IPOPT)"
SHIPPED_SOLUTION = Path(__file__).resolve().parent.parent / "cobra" / "quasistatic_solution.npz"
SHIPPED_GK_SOLUTION = SHIPPED_SOLUTION.with_name("gk_solution.npz")
#: the shipped designs with the unsteady lifting line (18 strips, cases/aircraft/lifting_line_18_strips.toml)
SHIPPED_LIFTING_LINE_DIR = SHIPPED_SOLUTION.parent / "lifting_line_18"
#: ``--finish trim``: the band of the finishing trim's speed (m/s)
TRIM_SPEED_BAND_M_S = (13.0, 17.0)
FINISHES = ("passing", "trim")
#: ``--finish trim`` from a start without multipliers (the passing designs, the trim rollout):
#: quasi-Newton iterations first (the exact Hessian alone from the passing quasistatic design
#: stalled with growing multipliers; quasi-Newton then exact Hessian converged, docs/ocp.md)
TRIM_QUASI_NEWTON_ITER = 300


@dataclass(frozen=True)
class CobraResult:
    summary: dict
    files: dict
    problem: object
    solution: object
    trajectory: object
    trajectory_1ms: object
    flights: dict = None    # GK: {(design, model): FlightTrajectory at 1 ms} of the comparison


def add_arguments(parser) -> None:
    parser.add_argument("--aircraft", default=None, help="aircraft case file (TOML); default cases/aircraft/default.toml")
    parser.add_argument("--aero", choices=("quasistatic", "gk"), default="quasistatic", help="aerodynamic model")
    parser.add_argument("--pitch-target-deg", type=float, default=90.0, help="pitch to reach (deg), default 90")
    parser.add_argument("--pitch-time-s", type=float, default=1.2, help="time of the pitch target (s), default 1.2")
    parser.add_argument("--horizon-s", type=float, default=3.5, help="horizon (s), default 3.5")
    parser.add_argument("--step-ms", type=float, default=10.0, help="OCP step h (ms), default 10")
    parser.add_argument("--steps-per-interval", type=int, default=10, help="steps per shooting interval, default 10")
    parser.add_argument("--max-iter", type=int, default=500, help="IPOPT iteration limit, default 500")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--warm-start", default=None, help="solution.npz of an earlier solve to start from")
    group.add_argument("--fresh", action="store_true", help="start from the trim rollout, not the shipped solution "
                       "(--aero gk: the delay homotopy from the quasistatic design)")
    parser.add_argument("--gk-solver", choices=("two-phase", "homotopy"), default="two-phase",
                        help="--aero gk from the quasistatic design: quasi-Newton then exact Hessian at the real "
                             "delays (default), or the homotopy in the delays")
    parser.add_argument("--compile-kernels", choices=("auto", "yes", "no"), default="auto",
                        help="C-compile the per-step derivative kernels (cached in ~/.cache/gkflight): GK ones "
                             "split into small blocks, quasistatic ones whole; auto: for GK designs on more than %d "
                             "strips" % COMPILE_ABOVE_STRIPS)
    parser.add_argument("--finish", choices=FINISHES, default="trim",
                        help="the terminal condition: trim (the last node is a trim of the step: level, wing rates 0, "
                             "controls held; default) or passing (near the start trim at the horizon)")
    parser.add_argument("--trim-speed-band", type=positive("m/s"), nargs=2, default=TRIM_SPEED_BAND_M_S, metavar=("LOW", "HIGH"),
                        help="--finish trim: the band of the finishing trim's speed (m/s), default %g %g"
                             % TRIM_SPEED_BAND_M_S)
    parser.add_argument("--hold-s", type=Range(0.0, unit="s"), default=3.0,
                        help="--finish trim: the 1 ms flight flies on this long with the last controls held, default 3")
    parser.add_argument("--strips", type=int, nargs=3, default=None, metavar=("WING", "TAIL", "FIN"),
                        help="design on these strip counts (wing per side, tail, fin); the 1 ms flight is on the "
                             "aircraft's own (default: the warm start's strips, else the aircraft's own)")
    parser.add_argument("--quasistatic-warm-start", default=None,
                        help="--aero gk: solution.npz of a quasistatic cobra of the same sizes to start the quasistatic "
                             "design from (default: the shipped one)")



def quasistatic_design_flown_with_gk(quasistatic: "CobraResult", out_dir=None) -> dict:
    """The seed's comparison for a solved quasistatic cobra alone (no GK design needed): its
    schedule flown with GK at 1 ms against its quasistatic 1 ms flight; the comparison numbers
    (``compare_designs``), and with ``out_dir`` the GK flight, ``gk_vs_quasistatic.png`` and
    ``side_views.png`` in it.  The paper runs this when no GK design is available."""
    problem = quasistatic.problem
    spec, config = problem.spec, problem.aircraft.config
    schedules = {"quasistatic": design_schedule_of(quasistatic)}
    pairs = [("quasistatic", "gk")] + ([("quasistatic", "quasistatic")] if quasistatic.trajectory_1ms is None else [])
    flights, failures = fly_designs(config, schedules, pairs, spec, spec.horizon_s)
    if quasistatic.trajectory_1ms is not None:
        flights[("quasistatic", "quasistatic")] = quasistatic.trajectory_1ms
        failed = quasistatic.summary.get("resimulation_1ms", {}).get("failed")
        if failed:
            failures[("quasistatic", "quasistatic")] = failed
    tip = wingtip_strip(problem.aircraft.strip_names)
    comparison = compare_designs(flights, failures, problem.aircraft, tip)
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        use_headless_backend()
        for (design, model), tr in flights.items():
            tr.save_npz(out / f"flight_{design}_design_{model}_1ms.npz")
        save_figure(plot_comparison(flights, tip), out / "gk_vs_quasistatic.png")
        save_figure(plot_side_views(flights, problem.aircraft), out / "side_views.png")
        write_json(out / "summary.json", {"study": "cobra quasistatic design flown with GK", "comparison": comparison})
    return comparison


def design_schedule_of(result: "CobraResult"):
    """The designed controls of a CobraResult as a ControlSchedule."""
    return design_schedule(result.problem, result.solution)


def _quasistatic_design(config, spec, quasistatic, warm_start, max_iter, quiet):
    """The quasistatic design the GK cobra compares with (and starts from): ``quasistatic`` (a
    CobraResult of the same spec) or a run of the quasistatic study (from ``warm_start``, default
    the shipped solution)."""
    if quasistatic is not None:
        return quasistatic
    if not quiet:
        print("cobra: the quasistatic design first", flush=True)
    return run_cobra(None, config, "quasistatic", spec.pitch_target_deg, spec.pitch_time_s, spec.horizon_s, spec.h,
                     spec.steps_per_interval, warm_start=warm_start, max_iter=max_iter, quiet=quiet,
                     **_finish_options(spec))


def _finish_options(spec) -> dict:
    """run_cobra's options of the spec's finish (none for the passing one)."""
    if spec.terminal == "passing":
        return {}
    return {"finish": spec.terminal, "trim_speed_band_m_s": spec.trim_speed_band_m_s, "hold_s": spec.hold_s}


def shipped_design(aero: str, config) -> Path:
    """The shipped design of ``aero`` a run on ``config`` starts from (a trimmed-finish design;
    the passing finish has the same variables, so it starts from it too, without multipliers):
    strip theory's, or with induced flow the lifting line's (SHIPPED_LIFTING_LINE_DIR; a file
    missing there: the design starts as without a warm start)."""
    if config.induced != "none":
        return SHIPPED_LIFTING_LINE_DIR / f"{aero}_solution.npz"
    return SHIPPED_GK_SOLUTION if aero == "gk" else SHIPPED_SOLUTION


def _problem_and_start(config, spec, aero, warm_start, fresh, design_strips, compile_kernels) -> tuple:
    """(problem, start or None, compile_kernels resolved): the cobra on the design aircraft (the
    strips the warm start was designed with, unless given) from the warm start (default the
    shipped design of ``aero`` unless ``fresh``; None: no file of these sizes)."""
    from gkflight.dynamics.aircraft import build_aircraft
    from gkflight.ocp.cobra import build_cobra
    gk = aero == "gk"
    shipped = shipped_design(aero, config)
    candidate = warm_start if warm_start is not None else (None if fresh else shipped)
    if design_strips is None and candidate is not None and Path(candidate).exists():
        design_strips = saved_strips(candidate)
    design_config = config if design_strips is None else config.with_strips(*design_strips)
    aircraft = build_aircraft(design_config, aero=aero, h=spec.h)
    if compile_kernels == "auto":
        compile_kernels = gk and aircraft.n_strips > COMPILE_ABOVE_STRIPS
    compile_kernels = bool(compile_kernels)
    problem = build_cobra(aircraft, spec, compile_kernels=compile_kernels,
                          kernel_blocks=kernel_blocks_for(aircraft.aero, compile_kernels))
    return problem, start_from_file(candidate, problem, strict=warm_start is not None), compile_kernels


def _progress(quiet: bool):
    return None if quiet else (lambda step: print(
        f"  delay scale {step.delay_scale:g}: {step.status}, {step.iterations} iterations, "
        f"{step.solve_time_s:.1f} s", flush=True))


def _summary(config, aero, spec, outcome, evaluation, compile_time, compiled) -> dict:
    """summary.json of one design (without the GK comparison)."""
    problem, solution, ms = outcome.problem, outcome.solution, outcome.problem.transcription
    spectrum = evaluation.spectrum
    return {
        "aircraft": config.name, "aero": aero, "induced": config.induced, "spec": spec.as_dict(),
        "converged": bool(solution.success), "solver_status": solution.status, "solver_message": solution.nlp.message,
        "most_violated_constraint": solution.nlp.most_violated, "max_violation": solution.nlp.max_violation,
        "iterations": outcome.iterations, "solve_time_s": outcome.solve_time_s,
        "polish_iterations": outcome.polish_iterations, "polish_time_s": outcome.polish_time_s,
        "solve_cpu_s": solution.timing["solve_cpu_s"],
        "time_per_iteration_s": outcome.solve_time_s / max(outcome.iterations, 1),
        "compile_time_s": compile_time, "kernel_compile_s": ms.compile_time_s,
        "kernels_compiled": compiled, "start": outcome.start,
        "homotopy": [step.as_dict() for step in outcome.phases],
        "N": ms.N, "M": ms.M, "h_s": spec.h, "variables": ms.n_w, "objective": solution.objective,
        "design_strips": list(design_strips_of(problem.aircraft.config)), "flown_strips": list(design_strips_of(config)),
        **evaluation.metrics, "max_defect": solution.max_defect,
        "resimulation_error": {"ocp_h": evaluation.replay_error, "h_1ms": evaluation.error_1ms},
        "resimulation_error_units": {"ocp_h": "max |state difference|", "h_1ms": "max |pitch difference| (deg)"},
        "resimulation_1ms": evaluation.summary_1ms,
        "resimulation_ocp_h_failed": evaluation.replay_failure,
        "spectrum": {"strip": evaluation.tip, "limit_k": spectrum.limit_k,
                     "fraction_above_limit_conservative": spectrum.energy_fraction_above(True),
                     "fraction_above_limit_optimistic": spectrum.energy_fraction_above(False),
                     "k99_conservative": spectrum.k_containing(0.99)},
    }


def _write(out, aero, spec, outcome, evaluation, comparison, summary) -> dict:
    """Every output file of the study into ``out`` (summary.json last); {key: path}."""
    problem, solution, ms = outcome.problem, outcome.solution, outcome.problem.transcription
    trajectory, fine, tip = evaluation.trajectory, evaluation.trajectory_1ms, evaluation.tip
    files = {"solution": save_solution(out / "solution.npz", problem, solution),
             "trajectory": trajectory.save_npz(out / "trajectory.npz")}
    if fine is not None:
        files["trajectory_1ms"] = fine.save_npz(out / "trajectory_1ms.npz")
    files["schedule"] = evaluation.schedule.save_csv(out / "schedule.csv", description=(
        f"cobra designed by gkflight cobra ({aero}, h = {spec.h * 1e3:g} ms, N = {ms.N}, M = {ms.M}); "
        f"{solution.status}"))
    use_headless_backend()
    from gkflight.cases.studies.flight_plots import plot_side_view
    files["cobra"] = save_figure(plot_cobra(trajectory, fine, tip, spec), out / "cobra.png")
    files["side_view"] = save_figure(plot_side_view(trajectory, problem.aircraft, 10), out / "side_view.png")
    files["wingtip_spectrum"] = save_figure(plot_spectrum(evaluation.spectrum, tip), out / "wingtip_spectrum.png")
    if comparison is not None and comparison[0]:
        flights, quasistatic_schedule, flown, flight_tip = comparison
        files["quasistatic_schedule"] = quasistatic_schedule.save_csv(
            out / "quasistatic_schedule.csv", description="quasistatic cobra design compared with the GK one")
        for (design, model), tr in flights.items():
            files[f"flight_{design}_design_{model}"] = tr.save_npz(out / f"flight_{design}_design_{model}_1ms.npz")
        files["gk_vs_quasistatic"] = save_figure(plot_comparison(flights, flight_tip), out / "gk_vs_quasistatic.png")
        files["wingtip_alpha_spectrum"] = save_figure(plot_alpha_spectrum(trajectory, evaluation.spectrum, tip),
                                                      out / "wingtip_alpha_spectrum.png")
        files["side_views"] = save_figure(plot_side_views(flights, flown), out / "side_views.png")
    files.update(_write_replays(out, problem, evaluation, comparison, summary))
    files["summary"] = write_json(out / "summary.json", summary)
    return files


def _write_replays(out, problem, evaluation, comparison, summary) -> dict:
    """``replay.html``: the OCP's trajectory and the 1 ms flight overlaid (the 1 ms flight in
    ``replay_1ms.html`` when flown on other strips); GK: ``replay_designs.html``, both designs
    flown with both models (failed flights marked)."""
    from gkflight.cases.studies.replay import write_replay
    ocp, fine = evaluation.trajectory, evaluation.trajectory_1ms
    ocp_label = f"OCP, h = {problem.spec.h * 1e3:g} ms"
    flown_1ms = fine is not None and fine.steps > 0
    failed_1ms = bool(evaluation.failure_1ms)
    if flown_1ms and tuple(fine.strip_names) == tuple(ocp.strip_names):
        files = {"replay": write_replay([ocp, fine], problem.aircraft, out, labels=[ocp_label, "1 ms"],
                                        failed=[False, failed_1ms])["replay"]}
    else:
        files = {"replay": write_replay(ocp, problem.aircraft, out, labels=[ocp_label])["replay"]}
        if flown_1ms:
            files["replay_1ms"] = write_replay(fine, evaluation.aircraft_1ms, out, name="replay_1ms.html",
                                               labels=["1 ms"], failed=[failed_1ms])["replay"]
    if comparison is not None and comparison[0]:
        flights, _, flown, _ = comparison
        table = summary["comparison"]["flights"]
        files["replay_designs"] = write_replay(
            list(flights.values()), flown, out, name="replay_designs.html",
            labels=[f"{design} design flown {model}" for design, model in flights],
            failed=[bool(table[f"{design}_design"][model]["failed"]) for design, model in flights],
            title="cobra designs flown with both models at 1 ms")["replay"]
    return files


def _report(solution, summary) -> None:
    fine = summary["resimulation_1ms"]
    print(f"cobra: {solution.nlp.message}")
    print(f"  max pitch {summary['max_pitch_deg']:.1f} deg, final altitude change "
          f"{summary['final_altitude_change_m']:+.2f} m, final speed {summary['final_speed_m_s']:.2f} m/s; "
          f"re-simulation error {summary['resimulation_error']['ocp_h']:.2g} (OCP h), 1 ms: max pitch "
          f"{fine.get('max_pitch_deg', float('nan')):.1f} deg")
    for design, rows in summary.get("comparison", {}).get("flights", {}).items():
        for model, row in rows.items():
            print(f"  {design} flown {model}: max pitch {row['max_pitch_deg']:.1f} deg, altitude "
                  f"{row['altitude_change_m']:+.2f} m, final speed {row['final_speed_m_s']:.1f} m/s, "
                  f"tip p < 0.5 for {row['tip_time_p_below_half_s']:.2f} s")


def _comparison(config, spec, evaluation, qs_result, summary) -> tuple:
    """The GK design and the quasistatic one flown with both models at 1 ms, into ``summary``;
    (flights, quasistatic schedule, flown aircraft, tip) for the files."""
    schedule = design_schedule_of(qs_result)
    flights, _, flown, tip, summary["comparison"] = compare_gk_with_quasistatic(
        config, evaluation, schedule, spec, qs_result.trajectory_1ms, qs_result.summary["resimulation_1ms"].get("failed"))
    summary["quasistatic_design"] = {key: qs_result.summary[key] for key in
                                     ("converged", "iterations", "start", "max_pitch_deg",
                                      "final_altitude_change_m", "resimulation_error")}
    return flights, schedule, flown, tip


def _trim_finish(spec, outcome, evaluation, summary):
    """The trimmed finish into ``summary``: ``trim_finish`` (the last node as a trim) and, with the
    1 ms flight, ``hold_1ms`` (that flight flown on ``spec.hold_s`` with the last controls held,
    its pitch against the design's final one); returns the hold flight (or None)."""
    summary["trim_finish"] = trim_finish_numbers(outcome.problem, outcome.solution)
    if evaluation.aircraft_1ms is None:
        return None
    flight, failure = fly_with_hold(evaluation.aircraft_1ms, evaluation.schedule, spec)
    summary["hold_1ms"] = {"failed": failure}
    if flight is not None and flight.steps:
        summary["hold_1ms"].update(hold_numbers(flight, spec.horizon_s, summary["final_pitch_deg"],
                                                spec.trim_flight_path_deg))
    return flight


def _config(aircraft_file):
    from gkflight.cases.paths import DEFAULT_AIRCRAFT
    from gkflight.dynamics.airframe import AircraftConfig, load_aircraft
    if isinstance(aircraft_file, AircraftConfig):
        return aircraft_file
    return load_aircraft(aircraft_file if aircraft_file is not None else DEFAULT_AIRCRAFT)


def run_cobra(out_dir=None, aircraft_file=None, aero="quasistatic", pitch_target_deg=90.0, pitch_time_s=1.2,
              horizon_s=3.5, h=0.01, steps_per_interval=10, warm_start=None, fresh=False, max_iter=500,
              quiet=True, quasistatic=None, quasistatic_warm_start=None, homotopy_scales=None,
              fly_fine=True, design_strips=None, gk_solver="two-phase", compile_kernels="auto",
              continuation_strips=CONTINUATION_STRIPS, overwrite=False, finish="trim",
              trim_speed_band_m_s=TRIM_SPEED_BAND_M_S, hold_s=3.0) -> CobraResult:
    """Design, verify and write the cobra.  ``warm_start``: a solution.npz (default: the shipped
    solution of ``aero`` when its sizes match, unless ``fresh``).  GK: ``quasistatic`` a
    CobraResult of the quasistatic cobra of the same spec (default: run it), the start of the
    homotopy (``homotopy_scales``, default ``CobraSpec.homotopy_scales``) and the comparison.
    ``design_strips`` (wing per side, tail, fin): design on the aircraft with these strip counts
    and fly the design at 1 ms on the full one (default: the strips the GK warm start was designed
    with, e.g. the shipped GK design's, else the aircraft's own).  ``gk_solver`` (GK from the
    quasistatic design): "two-phase" (:func:`gkflight.ocp.strategy.solve_two_phase` at the real
    delays: quasi-Newton, then the exact Hessian) or "homotopy" (the delay homotopy).
    ``compile_kernels`` (True, False or "auto": GK on more than ``COMPILE_ABOVE_STRIPS`` strips):
    the derivative kernels C-compiled in small blocks (``kernel_blocks="auto"``, cached).
    ``continuation_strips``: GK from the quasistatic design ("two-phase") on an aircraft with
    more strips than these: the two phases on these strips first, then the exact Hessian from
    that design on the design aircraft (the strip continuation; None: directly).
    ``finish``: "passing" or "trim" (the trimmed finish, its speed in ``trim_speed_band_m_s``; the
    1 ms flight then flies on ``hold_s`` with the last controls held: summary ``trim_finish``, ``hold_1ms``).
    ``out_dir`` (None: nothing written) follows the output-folder contract
    (:func:`gkflight.cases.studies.run_folder.output_folder`); an unconverged design is written
    (summary.json ``converged`` false) before the RuntimeError."""
    from gkflight.ocp.cobra import CobraSpec
    spec_options = {} if homotopy_scales is None else {"homotopy_scales": tuple(homotopy_scales)}
    if finish != "passing":
        spec_options.update(terminal=finish, trim_speed_band_m_s=tuple(trim_speed_band_m_s), hold_s=hold_s)
    spec = CobraSpec(horizon_s=horizon_s, h=h, steps_per_interval=steps_per_interval,
                     pitch_target_deg=pitch_target_deg, pitch_time_s=pitch_time_s, **spec_options)
    config = _config(aircraft_file)
    if design_strips is not None:
        config.with_strips(*design_strips)          # bad strip counts fail before any output
    folder = nullcontext() if out_dir is None else output_folder(out_dir, COMMAND, overwrite=overwrite)
    with folder as out, folder_solver_log(out):
        gk = aero == "gk"
        qs_result = (_quasistatic_design(config, spec, quasistatic, quasistatic_warm_start, max_iter, quiet)
                     if gk else None)
        start_time = time.perf_counter()
        problem, start, compiled = _problem_and_start(config, spec, aero, warm_start, fresh, design_strips,
                                                      compile_kernels)
        strategy = Strategy(max_iter, gk_solver, continuation_strips, compiled, verbose=not quiet,
                            quasi_newton_iter=TRIM_QUASI_NEWTON_ITER if spec.terminal == "trim" else 0)
        from_quasistatic = gk and start is None
        ms = problem.transcription
        ms.solver()  # build the solver (derivative Functions) before timing the solve
        compile_time = time.perf_counter() - start_time
        if not quiet:
            source = gk_start_description(problem, strategy) if from_quasistatic else (start or Start()).description
            design, flown = design_strips_of(problem.aircraft.config), design_strips_of(config)
            strips = f"{problem.aircraft.n_strips} strips" + (
                "" if design == flown else f" {list(design)} (the warm start's; flown at 1 ms on {list(flown)})")
            print(f"cobra: {config.name}, aero={aero}, N = {ms.N} x M = {ms.M} steps of {h * 1e3:g} ms, "
                  f"{ms.n_w} variables, {strips}; start from {source}", flush=True)
        if from_quasistatic:
            outcome = solve_gk_from_quasistatic(problem, qs_result.solution, strategy, progress=_progress(quiet))
        else:
            outcome = solve_from_start(problem, start or Start(), strategy)
        evaluation = evaluate_design(outcome.problem, outcome.solution, config, fly_fine)
        summary = _summary(config, aero, spec, outcome, evaluation, compile_time, compiled)
        hold_flight = _trim_finish(spec, outcome, evaluation, summary) if spec.terminal == "trim" else None
        comparison = _comparison(config, spec, evaluation, qs_result, summary) if gk and qs_result is not None else None
        files = {} if out is None else _write(out, aero, spec, outcome, evaluation, comparison, summary)
        if out is not None and hold_flight is not None:
            files["trajectory_hold_1ms"] = hold_flight.save_npz(out / "trajectory_hold_1ms.npz")
        if not quiet:
            _report(outcome.solution, summary)
        result = CobraResult(summary, files, outcome.problem, outcome.solution, evaluation.trajectory,
                             evaluation.trajectory_1ms, None if comparison is None else comparison[0])
        if not outcome.solution.success:
            raise RuntimeError(outcome.solution.nlp.message + (f"; outputs in {out_dir}" if out is not None else ""))
    return result if out is None else replace(result, files=moved(result.files, out, out_dir))


def run(args) -> int:
    run_cobra(out_dir=args.out, aircraft_file=args.aircraft, aero=args.aero, pitch_target_deg=args.pitch_target_deg,
              pitch_time_s=args.pitch_time_s, horizon_s=args.horizon_s, h=args.step_ms * 1e-3,
              steps_per_interval=args.steps_per_interval, warm_start=args.warm_start, fresh=args.fresh,
              max_iter=args.max_iter, quiet=args.quiet, quasistatic_warm_start=args.quasistatic_warm_start,
              gk_solver=args.gk_solver, finish=args.finish, trim_speed_band_m_s=tuple(args.trim_speed_band),
              hold_s=args.hold_s, design_strips=None if args.strips is None else tuple(args.strips),
              compile_kernels={"auto": "auto", "yes": True, "no": False}[args.compile_kernels])
    return 0
