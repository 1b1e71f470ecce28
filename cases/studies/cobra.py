"""Study ``gkflight cobra``: design a Pugachev cobra by direct multiple shooting (docs/ocp.md).

    gkflight cobra --out DIR [--aircraft FILE] [--aero quasistatic|gk] [--pitch-target-deg X]
                   [--pitch-time-s T1] [--horizon-s T] [--step-ms H] [--steps-per-interval M]
                   [--warm-start FILE | --fresh] [--max-iter N]

Solves the cobra OCP of :mod:`gkflight.ocp.cobra` (IPOPT through ``gkflight.ocp.nlp``),
re-simulates the designed controls at the OCP's step and at 1 ms, and writes
``summary.json``, ``schedule.csv`` (flown exactly by ``gkflight simulate --schedule``),
``trajectory.npz`` (the OCP's trajectory), ``trajectory_1ms.npz``, ``solution.npz`` (primal
and dual, a warm start for another solve), figures (``cobra.png``: pitch, alpha, altitude,
speed, wing angles; ``side_view.png`` with equal axes; ``wingtip_spectrum.png``).
A failed solve still writes everything, with ``converged: false`` and the most violated
constraint by name, and exits with code 1.  Python: :func:`run_cobra`.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gkflight.cases.studies._output import prepare_output, save_figure, use_headless_backend, write_json

COMMAND = "cobra"
HELP = "design a Pugachev cobra: direct multiple shooting over the variational step (IPOPT)"
SHIPPED_SOLUTION = Path(__file__).resolve().parent.parent / "cobra" / "quasistatic_solution.npz"


@dataclass(frozen=True)
class CobraResult:
    summary: dict
    files: dict
    problem: object
    solution: object
    trajectory: object
    trajectory_1ms: object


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
    group.add_argument("--fresh", action="store_true", help="start from the trim rollout, not the shipped solution")


def load_warm_start(path, problem):
    """(w, lam_x, lam_g) from a solution.npz of a transcription of the same sizes, else None."""
    ms = problem.transcription
    with np.load(path) as data:
        if int(data["n_w"]) != ms.n_w:
            return None
        lam_x, lam_g = data["lam_x"], data["lam_g"]
        if lam_x.size != ms.n_w or lam_g.size != ms.solver().n_g:
            lam_x, lam_g = None, None
        return data["w"], lam_x, lam_g


def save_solution(path, problem, solution) -> Path:
    ms = problem.transcription
    np.savez_compressed(path, n_w=ms.n_w, w=solution.y * ms.nominal, lam_x=solution.lam_x, lam_g=solution.lam_g,
                        states=solution.states, controls=solution.controls, h=ms.h, n_intervals=ms.N,
                        steps_per_interval=ms.M)
    return Path(path)


def _wingtip_spectrum(trajectory, aircraft):
    from gkflight.dynamics.validity import reduced_frequency_spectrum
    tip = [n for n in trajectory.strip_names if n.startswith("left_wing")][-1]
    index = trajectory.strip_names.index(tip)
    return tip, reduced_frequency_spectrum(trajectory.t_half, trajectory.alpha[:, index], trajectory.U[:, index],
                                           float(aircraft.semichords()[index]))


def plot_cobra(trajectory, trajectory_fine, tip, spec):
    import matplotlib.pyplot as plt
    from gkflight.ocp.cobra import pitch_of

    figure, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    runs = [(trajectory, "C0-", "OCP")] + ([] if trajectory_fine is None else [(trajectory_fine, "k--", "re-simulated")])
    for tr, style, label in runs:
        label = f"{label}, h = {tr.h * 1e3:g} ms"
        index = tr.strip_names.index(tip)
        axes[0, 0].plot(tr.t, np.degrees(pitch_of(tr.q)), style, label=label)
        axes[0, 1].plot(tr.t_half, np.degrees(tr.alpha[:, index]), style, label=label)
        axes[1, 0].plot(tr.t, -tr.r[:, 2] + tr.r[0, 2], style, label=label)
        axes[1, 1].plot(tr.t_half, np.linalg.norm(tr.v_half, axis=1), style, label=label)
    axes[0, 0].axhline(spec.pitch_target_deg, color="C3", lw=0.8)
    axes[0, 0].set_ylabel("pitch 2 atan2(q2, q0) (deg)")
    axes[0, 1].set_ylabel(f"alpha, {tip} (deg)")
    axes[1, 0].set_ylabel("altitude change (m)")
    axes[1, 1].set_ylabel("speed (m/s)")
    for i, name in enumerate(("sweep", "dihedral", "incidence")):
        axes[2, 0].plot(trajectory.t, np.degrees(trajectory.s[:, i]), label=name)
    axes[2, 0].set_ylabel("wing angles (deg)")
    axes[2, 1].plot(trajectory.t, np.degrees(trajectory.controls[:, 1]), label="elevator (deg)")
    axes[2, 1].plot(trajectory.t, 100 * trajectory.controls[:, 0], label="throttle (%)")
    for ax in axes.ravel():
        ax.grid(True)
        ax.legend(fontsize=7)
    axes[2, 0].set_xlabel("t (s)")
    axes[2, 1].set_xlabel("t (s)")
    figure.suptitle("Cobra designed by direct multiple shooting")
    return figure


def plot_spectrum(spectrum, tip):
    import matplotlib.pyplot as plt
    figure, ax = plt.subplots(figsize=(7, 4))
    ax.semilogy(spectrum.k_conservative[1:], np.degrees(spectrum.amplitude[1:]) + 1e-12, "C3",
                label="k = b omega / U_min (conservative)")
    ax.semilogy(spectrum.k_optimistic[1:], np.degrees(spectrum.amplitude[1:]) + 1e-12, "C0", alpha=0.7,
                label="k = b omega / U_max")
    ax.axvline(spectrum.limit_k, color="k", lw=0.8)
    ax.set_xlim(0, 3 * spectrum.limit_k)
    ax.set_xlabel("reduced frequency k")
    ax.set_ylabel(f"alpha amplitude, {tip} (deg)")
    ax.legend(fontsize=8)
    ax.grid(True)
    return figure


def run_cobra(out_dir=None, aircraft_file=None, aero="quasistatic", pitch_target_deg=90.0, pitch_time_s=1.2,
              horizon_s=3.5, h=0.01, steps_per_interval=10, warm_start=None, fresh=False, max_iter=500,
              quiet=True) -> CobraResult:
    """Design, verify and write the cobra.  ``warm_start``: a solution.npz (default: the shipped
    quasistatic solution when its sizes match, unless ``fresh``)."""
    from gkflight.dynamics import simulate as sim
    from gkflight.dynamics.aircraft import build_aircraft
    from gkflight.dynamics.airframe import load_aircraft
    from gkflight.cases.paths import DEFAULT_AIRCRAFT
    from gkflight.cases.studies.flight_plots import plot_side_view
    from gkflight.ocp.cobra import (CobraSpec, build_cobra, design_metrics, design_schedule, level_flight_start,
                                    ocp_trajectory, pitch_of, resimulate)

    spec = CobraSpec(horizon_s=horizon_s, h=h, steps_per_interval=steps_per_interval,
                     pitch_target_deg=pitch_target_deg, pitch_time_s=pitch_time_s)
    config = load_aircraft(aircraft_file if aircraft_file is not None else DEFAULT_AIRCRAFT)
    out = prepare_output(out_dir) if out_dir is not None else None
    start = time.perf_counter()
    aircraft = build_aircraft(config, aero=aero, h=h)
    problem = build_cobra(aircraft, spec)
    ms = problem.transcription
    guess, lam_x, lam_g, guess_source = None, None, None, "trim rollout"
    candidate = warm_start if warm_start is not None else (None if fresh else SHIPPED_SOLUTION)
    if candidate is not None and Path(candidate).exists():
        loaded = load_warm_start(candidate, problem)
        if loaded is not None:
            guess, lam_x, lam_g = loaded
            guess_source = str(candidate)
        elif warm_start is not None:
            raise ValueError(f"{warm_start}: warm start has other sizes than this problem (N, M, state)")
    if guess is None:
        guess = problem.initial_guess()
    ms.solver()  # build the solver (derivative Functions) before timing the solve
    compile_time = time.perf_counter() - start
    if not quiet:
        print(f"cobra: {config.name}, aero={aero}, N = {ms.N} x M = {ms.M} steps of {h * 1e3:g} ms, "
              f"{ms.n_w} variables; start from {guess_source}")
    solution = problem.solve(guess, lam_x=lam_x, lam_g=lam_g, warm_start=lam_g is not None, max_iter=max_iter,
                             verbose=not quiet)
    polish_iterations, polish_time_s = 0, 0.0
    iterations, solve_time_s = solution.iterations, solution.solve_time_s
    if solution.success and lam_g is None:
        # polish: a primal-dual warm start from the converged point (a few IPOPT iterations)
        # drives the unscaled defects from about 1e-9 to about 1e-11, so the design replays to
        # <= 1e-8 over all its steps (a fresh full-size solve alone replayed to 2.2e-8)
        polished = problem.solve(solution, warm_start=True, max_iter=max_iter, verbose=not quiet)
        polish_iterations, polish_time_s = polished.iterations, polished.solve_time_s
        if polished.success:
            solution = polished
    metrics = design_metrics(problem, solution)
    trajectory = ocp_trajectory(problem, solution)
    # the designed controls as the schedule file, flown by the simulator at the OCP's h and at
    # 1 ms (from its own trim at 1 ms, as `gkflight simulate --schedule` does)
    schedule = design_schedule(problem, solution)
    failure_ocp, failure_fine, error_ocp, trajectory_fine = None, None, float("nan"), None
    try:
        replay = resimulate(aircraft, problem.x0, schedule, horizon_s)
        error_ocp = float(np.abs(replay.states - problem.full_states(solution.states)).max())
    except (sim.SimulationError, ValueError) as error:   # a failed design may break a limit
        failure_ocp = str(error)
    fine = build_aircraft(config, aero=aero, h=1e-3)
    x0_fine, _ = level_flight_start(fine, spec.speed_m_s, altitude=spec.altitude_m)
    try:
        trajectory_fine = resimulate(fine, x0_fine, schedule, horizon_s)
    except sim.SimulationError as error:
        failure_fine, trajectory_fine = str(error), error.trajectory
    except ValueError as error:
        failure_fine = str(error)
    fine_summary, error_fine = {"failed": failure_fine}, float("nan")
    if trajectory_fine is not None and trajectory_fine.steps:
        pitch_fine = np.degrees(pitch_of(trajectory_fine.q))
        stride = int(round(h / 1e-3))
        pitch_ocp = np.degrees(pitch_of(trajectory.q))
        common = min(pitch_ocp.size, (pitch_fine.size - 1) // stride + 1)
        error_fine = float(np.abs(pitch_fine[::stride][:common] - pitch_ocp[:common]).max())
        v_fine = trajectory_fine.v_half[-1]
        fine_summary.update({"max_pitch_deg": float(pitch_fine.max()), "final_pitch_deg": float(pitch_fine[-1]),
                             "final_pitch_minus_trim_deg": float(pitch_fine[-1] - pitch_fine[0]),
                             "final_flight_path_deg": math.degrees(math.atan2(-v_fine[2], v_fine[0])),
                             "final_altitude_change_m": float(trajectory_fine.r[0, 2] - trajectory_fine.r[-1, 2])})
    tip, spectrum = _wingtip_spectrum(trajectory, aircraft)
    summary = {
        "aircraft": config.name, "aero": aero, "spec": spec.as_dict(),
        "converged": bool(solution.success), "solver_status": solution.status, "solver_message": solution.nlp.message,
        "most_violated_constraint": solution.nlp.most_violated, "max_violation": solution.nlp.max_violation,
        "iterations": iterations, "solve_time_s": solve_time_s,
        "polish_iterations": polish_iterations, "polish_time_s": polish_time_s,
        "solve_cpu_s": solution.timing["solve_cpu_s"],
        "time_per_iteration_s": solve_time_s / max(iterations, 1),
        "compile_time_s": compile_time, "start": guess_source,
        "N": ms.N, "M": ms.M, "h_s": h, "variables": ms.n_w, "objective": solution.objective,
        **metrics, "max_defect": solution.max_defect,
        "resimulation_error": {"ocp_h": error_ocp, "h_1ms": error_fine},
        "resimulation_error_units": {"ocp_h": "max |state difference|", "h_1ms": "max |pitch difference| (deg)"},
        "resimulation_1ms": fine_summary,
        "resimulation_ocp_h_failed": failure_ocp,
        "spectrum": {"strip": tip, "limit_k": spectrum.limit_k,
                     "fraction_above_limit_conservative": spectrum.energy_fraction_above(True),
                     "fraction_above_limit_optimistic": spectrum.energy_fraction_above(False),
                     "k99_conservative": spectrum.k_containing(0.99)},
    }
    files = {}
    if out is not None:
        files["solution"] = save_solution(out / "solution.npz", problem, solution)
        files["trajectory"] = trajectory.save_npz(out / "trajectory.npz")
        if trajectory_fine is not None:
            files["trajectory_1ms"] = trajectory_fine.save_npz(out / "trajectory_1ms.npz")
        files["schedule"] = schedule.save_csv(out / "schedule.csv", description=(
            f"cobra designed by gkflight cobra ({aero}, h = {h * 1e3:g} ms, N = {ms.N}, M = {ms.M}); "
            f"{solution.status}"))
        use_headless_backend()
        files["cobra"] = save_figure(plot_cobra(trajectory, trajectory_fine, tip, spec), out / "cobra.png")
        files["side_view"] = save_figure(plot_side_view(trajectory, aircraft, 10), out / "side_view.png")
        files["wingtip_spectrum"] = save_figure(plot_spectrum(spectrum, tip), out / "wingtip_spectrum.png")
        files["summary"] = write_json(out / "summary.json", summary)
    if not quiet:
        print(f"cobra: {solution.nlp.message}")
        print(f"  max pitch {metrics['max_pitch_deg']:.1f} deg, final altitude change "
              f"{metrics['final_altitude_change_m']:+.2f} m, final speed {metrics['final_speed_m_s']:.2f} m/s; "
              f"re-simulation error {error_ocp:.2g} (OCP h), 1 ms: max pitch "
              f"{fine_summary.get('max_pitch_deg', float('nan')):.1f} deg")
    result = CobraResult(summary, files, problem, solution, trajectory, trajectory_fine)
    if not solution.success:
        raise RuntimeError(solution.nlp.message + (f"; outputs in {out}" if out is not None else ""))
    return result


def run(args) -> int:
    run_cobra(out_dir=args.out, aircraft_file=args.aircraft, aero=args.aero, pitch_target_deg=args.pitch_target_deg,
              pitch_time_s=args.pitch_time_s, horizon_s=args.horizon_s, h=args.step_ms * 1e-3,
              steps_per_interval=args.steps_per_interval, warm_start=args.warm_start, fresh=args.fresh,
              max_iter=args.max_iter, quiet=args.quiet)
    return 0
