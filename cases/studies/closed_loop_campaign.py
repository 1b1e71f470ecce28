"""``gkflight montecarlo --closed-loop``: a design flown open and closed loop on the same
dispersed cases (docs/tracking.md, docs/campaigns.md).

The tracker (``ocp.tracking``) is computed once on the client from the nominal design (or read
from a saved gains file) and sent to each worker once (``campaigns.flight.ship_controller``);
every case of the dispersion file is flown twice from the same draw: ``loop="open"`` (the
design's controls, then the hold trim's, no feedback) and ``loop="closed"``, each with a hold
of ``hold_s`` seconds after the manoeuvre.  Success: the open-loop study's criterion
(``SuccessCriterion``) and the hold (pitch within ``hold_tol_deg`` of the hold trim's, flight
path within it of level, throughout the hold).  Resumable as ``gkflight montecarlo``.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from gkflight.cases.studies.montecarlo import (COMMAND, HOLD, HOLD_TOL, METRICS, RUNS, STEP_MS, COMPILE_MIN_STEPS,
                                               dispersion_spec, statistics, wilson_interval, write_cases_csv)
from gkflight.cases.studies.report import write_index
from gkflight.cases.studies.run_folder import output_folder, save_figure, use_headless_backend, write_json

__all__ = ["TRACKED_METRICS", "ClosedLoopResult", "build_tracked_cases", "run_closed_loop_montecarlo"]

TRACKED_METRICS = ("max_pitch_error_deg", "hold_max_pitch_deviation_deg", "hold_max_air_attitude_deviation_deg",
                   "hold_max_abs_flight_path_deg",
                   "max_saturated_s")


@dataclass(frozen=True)
class ClosedLoopResult:
    summary: dict
    open_cases: tuple
    closed_cases: tuple
    open_results: tuple
    closed_results: tuple
    gains: object
    files: dict


def build_tracked_cases(design, aircraft_file=None, dispersions_file=None, runs=100, aero="gk", h=1e-3, seed=1,
                        criterion=None, compile=None, hold_s=3.0, hold_tol_deg=5.0, period_s=None, noise_file=None,
                        delay_periods=0, design_check=True):
    """(open cases, closed cases (nominal first in each), aircraft, spec, gains, controller): the
    tracker computed once from ``design`` on the nominal aircraft."""
    from gkflight.cases.campaigns.flight import (Start, SuccessCriterion, TrackedFlightCase, controller_key)
    from gkflight.cases.paths import DEFAULT_AIRCRAFT
    from gkflight.cases.studies.tracking_plots import pitch_deg
    from gkflight.dynamics.aircraft import build_aircraft
    from gkflight.dynamics.airframe import load_aircraft
    from gkflight.dynamics.controller import load_noise_spec, sensing_from_spec
    from gkflight.ocp.tracking import gains_from_file

    config = aircraft_file if hasattr(aircraft_file, "wing") else load_aircraft(
        DEFAULT_AIRCRAFT if aircraft_file is None else aircraft_file)
    config = config.replace(source=Path(config.source).name)
    spec = dispersion_spec(dispersions_file, config.wing.aerofoil)
    aircraft = build_aircraft(config, aero=aero, h=h)
    # the reference flown by the fast kernel: the kernel the (compiled) cases fly
    gains = gains_from_file(aircraft, design, period_s, compile=True, check=design_check)
    duration = (gains.reference_states.shape[0] - 1) * h + float(hold_s)
    if compile is None:
        compile = runs * duration / h >= COMPILE_MIN_STEPS
    layout = aircraft.state_layout
    sensing = None
    if noise_file is not None or delay_periods:
        try:
            noise = None if noise_file is None else load_noise_spec(noise_file)
            sensing = sensing_from_spec(layout, noise, delay_periods)    # each case seeds its noise
        except ValueError as error:
            raise ValueError(f"{noise_file}: {error}" if noise_file and str(noise_file) not in str(error)
                             else str(error)) from None
    controller = gains.controller(aircraft, sensing)
    x0 = gains.reference_states[0]
    start = Start(float(np.linalg.norm(x0[layout.v])), tuple(float(v) for v in x0),
                  tuple(float(v) for v in gains.reference_controls[1]), float(pitch_deg(x0[layout.q])[0]))
    key = controller_key(controller)
    common = dict(aircraft=config, aero=aero, h=float(h), duration_s=duration, schedule=None, start=start,
                  seed=int(seed), criterion=criterion or SuccessCriterion(), compile=bool(compile),
                  record_every=max(1, int(round(0.01 / h))), gust_shape=spec.gust_shape, controller_key=key,
                  hold_s=float(hold_s), hold_tol_deg=float(hold_tol_deg))
    draws = [(-1, spec.nominal())] + [(i, spec.draw(seed, i)) for i in range(int(runs))]
    cases = {loop: tuple(TrackedFlightCase(draw=draw, index=i, loop=loop, **common) for i, draw in draws)
             for loop in ("open", "closed")}
    return cases["open"], cases["closed"], aircraft, spec, gains, controller


def _loop_summary(results) -> dict:
    dispersed = results[1:]
    successes = sum(bool(r["success"]) for r in dispersed)
    n = len(dispersed)
    return {"success_count": successes, "success_rate": successes / n,
            "success_rate_95": list(wilson_interval(successes, n)),
            "failed_steps": sum(bool(r["failed"]) for r in dispersed),
            "statistics": {m: statistics([r[m] for r in dispersed]) for m in METRICS + TRACKED_METRICS},
            "nominal": {m: results[0][m] for m in METRICS + TRACKED_METRICS}
            | {"success": bool(results[0]["success"]), "failed": bool(results[0]["failed"])}}


def _figures(out, open_results, closed_results, controller, hold_start) -> dict:
    from gkflight.cases.studies.tracking_plots import plot_control_usage, plot_open_closed_fans, plot_tracking_error

    use_headless_backend()
    files = {"fans": save_figure(plot_open_closed_fans(open_results, closed_results, hold_start), out / "fans.png")}
    errors = {"open loop, nominal": (open_results[0]["t_error"], open_results[0]["pitch_error_deg"]),
              "closed loop, nominal": (closed_results[0]["t_error"], closed_results[0]["pitch_error_deg"])}
    figure = plot_tracking_error([(r["t_error"], r["pitch_error_deg"]) for r in closed_results[1:]], hold_start,
                                 "closed-loop tracking error, dispersed cases")
    for label, (t, e) in errors.items():
        figure.axes[0].plot(t, e, lw=1.5, label=label)
    figure.axes[0].legend(fontsize=8)
    files["tracking_error"] = save_figure(figure, out / "tracking_error.png")
    saturated = np.max([r["saturated_s"] for r in closed_results[1:]], axis=0) if len(closed_results) > 1 else None
    files["control_usage"] = save_figure(plot_control_usage(
        [r["t"] for r in closed_results], [r["controls"] for r in closed_results], controller.limits, saturated,
        "closed-loop control usage (at limit: longest over the cases)"), out / "control_usage.png")
    return files


def _write_replay(out, aircraft, open_results, closed_results):
    """replay.html of both fans overlaid (open and closed loop on the same draws, failed cases
    marked; the nominal flights' strips coloured), with the flown joint angles and surfaces."""
    from gkflight.cases.studies.flight_frames import frames_from_states
    from gkflight.cases.studies.replay import write_replay
    from gkflight.dynamics.aircraft import CONTROLS

    frames = []
    for loop, results in (("open", open_results), ("closed", closed_results)):
        for r in results:
            if not np.isfinite(r["states"][0]).all():
                continue          # an unphysical draw never flew: cases_*.csv gives its reason
            name = "nominal" if r["index"] < 0 else f"case {r['index']}"
            frames.append(frames_from_states(r["t"], r["states"], aircraft.state_layout,
                                             gravity=aircraft.config.environment.gravity_m_s2,
                                             joint_angles=r["controls"][:, CONTROLS.angles],
                                             surfaces=r["controls"][:, CONTROLS.surfaces],
                                             label=f"{loop} loop, {name}", failed=not bool(r["success"])))
    return write_replay(frames, aircraft, out, separation_tracks=1)["replay"]


def run_closed_loop_montecarlo(out_dir, design, runs=100, dispersions_file=None, workers=None, scheduler=None,
                               aircraft_file=None, aero="gk", h=1e-3, seed=1, criterion=None, compile=None,
                               hold_s=3.0, hold_tol_deg=5.0, period_s=None, noise_file=None, delay_periods=0,
                               quiet=True, overwrite=False, executor=None, design_check=True) -> ClosedLoopResult:
    """Run the closed-loop campaign into ``out_dir`` (resumable; module docstring).  ``design_check``
    False: a design of another aircraft or strip count is tracked along this aircraft's own
    flight of its controls (:func:`gkflight.ocp.tracking.load_design` ``check=False``)."""
    from gkflight.cases.campaigns.engine import CaseStore, content_hash, make_executor, run_campaign
    from gkflight.cases.campaigns.flight import fly_case, ship_controller

    RUNS.check("runs", runs)
    STEP_MS.check("step (h in ms)", h * 1e3)
    HOLD.check("hold_s", hold_s)
    HOLD_TOL.check("hold_tol_deg", hold_tol_deg)
    inputs = {"closed_loop": True, "design": str(design), "design_check": bool(design_check), "aero": aero,
              "dispersions": None if dispersions_file is None else str(dispersions_file),
              "aircraft": content_hash(aircraft_file) if hasattr(aircraft_file, "wing") else (
                  None if aircraft_file is None else str(aircraft_file)),
              "step_ms": h * 1e3, "seed": seed, "criterion": None if criterion is None else asdict(criterion),
              "compile": compile, "hold_s": hold_s, "hold_tol_deg": hold_tol_deg, "period_s": period_s,
              "noise": None if noise_file is None else str(noise_file), "delay_periods": delay_periods}
    with output_folder(out_dir, COMMAND, overwrite=overwrite, resumable=True, inputs=inputs) as out:
        wall_start = time.perf_counter()
        open_cases, closed_cases, aircraft, spec, gains, controller = build_tracked_cases(
            design, aircraft_file, dispersions_file, runs, aero, h, seed, criterion, compile, hold_s, hold_tol_deg,
            period_s, noise_file, delay_periods, design_check)
        gains_file = gains.save_npz(out / "gains.npz")
        own = executor is None
        executor = make_executor(workers, scheduler, quiet=True) if own else executor
        try:
            ship_controller(executor, controller)
            if not quiet:
                print(f"montecarlo --closed-loop: {runs} cases + nominal, open and closed loop, {aircraft.n_strips} "
                      f"strips, {aero}, {open_cases[0].duration_s:g} s (hold {hold_s:g} s) at h = {h * 1e3:g} ms, "
                      f"controller every {gains.period_s * 1e3:g} ms; engine: {executor.describe()}")
            run = run_campaign(open_cases + closed_cases, fly_case, CaseStore(out / "cases"), executor,
                               progress=not quiet, label="montecarlo")
            engine = executor.describe()
        finally:
            if own:
                executor.close()
        n = len(open_cases)
        open_results, closed_results = run.results[:n], run.results[n:]
        hold_start = open_cases[0].duration_s - hold_s
        summary = {
            "study": COMMAND, "loops": "open and closed loop on the same cases", "aircraft": aircraft.config.name,
            "design": str(design),
            "dispersions_file": str(dispersions_file) if dispersions_file else "cases/dispersions/default.json",
            "dispersions": {name: asdict(d) for name, d in spec.distributions},
            "aero": aero, "h_s": h, "duration_s": open_cases[0].duration_s, "hold_s": hold_s,
            "hold_tol_deg": hold_tol_deg, "strips": aircraft.n_strips, "seed": seed, "runs": n - 1,
            "compiled": open_cases[0].compile, "controller_period_s": gains.period_s,
            "sensing": asdict(controller.sensing), "weights": gains.weights.as_dict(),
            "criterion": asdict(open_cases[0].criterion),
            "open_loop": _loop_summary(open_results), "closed_loop": _loop_summary(closed_results),
            "engine": engine, "computed": run.computed, "reused": run.reused,
            "campaign_wall_time_s": run.wall_time_s, "wall_time_s": time.perf_counter() - wall_start,
        }
        files = {"gains": gains_file,
                 "cases_open": write_cases_csv(out / "cases_open.csv", open_cases, open_results),
                 "cases_closed": write_cases_csv(out / "cases_closed.csv", closed_cases, closed_results)}
        files |= _figures(out, open_results, closed_results, controller, hold_start)
        files["replay"] = _write_replay(out, aircraft, open_results, closed_results)
        files["summary"] = write_json(out / "summary.json", summary)
        files["index"] = write_index(out)
    if not quiet:
        for label, key in (("open loop", "open_loop"), ("closed loop", "closed_loop")):
            part = summary[key]
            low, high = part["success_rate_95"]
            print(f"montecarlo: {label}: success {part['success_count']}/{n - 1} = {part['success_rate']:.1%} "
                  f"(95% {low:.1%}..{high:.1%})")
    return ClosedLoopResult(summary, open_cases, closed_cases, open_results, closed_results, gains, files)
