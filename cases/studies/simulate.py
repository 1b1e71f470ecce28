"""Study ``gkflight simulate``: forward flight simulation of a morphing-wing aircraft.

    gkflight simulate --out DIR [--aircraft FILE] [--duration T] [--schedule FILE]
                      [--aero gk|quasistatic|none] [--gravity G] [--speed V0] [--step-ms H]
                      [--untrimmed]

Starts from steady wings-level flight at ``--speed`` (pitch, elevator and throttle solved
for; an error if there is none within the controls' limits, unless ``--untrimmed``: then
wings level at pitch 0 with the schedule's first controls), then follows the control
schedule (default ``cases/schedules/pitch_up.json``).
Schedule columns that are absent (throttle, elevator, rudder) hold the level-flight
values.  Writes ``trajectory.npz``, figures (PNG) and ``summary.json`` into DIR.
The Python entry point is :func:`run_simulation`.

    gkflight simulate --track DESIGN [--hold-s 3] [--controller-period-ms T] [--noise FILE]
                      [--delay-periods D] [--noise-seed S] ... --out DIR

flies a design closed loop (docs/tracking.md): DESIGN is a ``solution.npz`` of ``gkflight
cobra`` (the time-varying LQR gains are computed along it, once, and written as
``gains.npz``) or a saved ``gains.npz``.  The flight starts at the design's own trimmed start
(``--speed`` and ``--schedule`` are not used), flies the manoeuvre and then ``--hold-s``
seconds of LQR hold at the final trim (``--duration`` is not used), compiled by default
(``--no-compile``: the reference rollout, the law once per period in Python).  The summary's
``tracking`` section and ``tracking_error.png`` / ``control_usage.png`` show the pitch error
to the reference, the hold, and the time each control spends at a limit.
"""
from __future__ import annotations

import dataclasses
import sys
import time
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from gkflight.cases.paths import DEFAULT_AIRCRAFT, PITCH_UP_SCHEDULE
from gkflight.cases.studies.arguments import Range, positive
from gkflight.cases.studies.run_folder import moved, output_folder, save_figure, use_headless_backend, write_json

COMMAND = "simulate"
HELP = "3-D flight simulation (strip-theory GK aerodynamics, variational integrator)"
DEFAULT_SCHEDULE = PITCH_UP_SCHEDULE
#: the library's errors name Python arguments; the CLI shows this study's flags (``cli.ARGUMENT_FLAGS``)
ARGUMENT_FLAGS = (("untrimmed=True", "--untrimmed"),)

__all__ = ["COMMAND", "HELP", "DEFAULT_SCHEDULE", "ARGUMENT_FLAGS", "SimulationResult", "add_arguments", "run_simulation",
           "trimmed_start", "run"]

DURATION = positive("s")
SPEED = positive("m/s")
STEP_MS = Range(0.0, 1000.0, low_open=True, unit="ms")
GRAVITY = Range(0.0, 100.0, unit="m/s^2")  # as the case file's environment.gravity_m_s2
HOLD = Range(0.0, 600.0, unit="s")
DELAY = Range(0, 1000, integer=True)


@dataclass(frozen=True)
class SimulationResult:
    """What the study produced: trajectory, summary numbers and the files written."""

    trajectory: object
    summary: dict
    files: dict
    aircraft: object


def add_arguments(parser) -> None:
    from gkflight.ocp.design_reference import REFERENCE_KINDS

    parser.add_argument("--aircraft", default=None, help="aircraft case file (TOML); default cases/aircraft/default.toml")
    parser.add_argument("--duration", type=DURATION, default=3.0, help="simulated time (s), default 3")
    parser.add_argument("--schedule", default=None,
                        help="control schedule (JSON/CSV; degrees or radians, optional rate columns and "
                             "hermite interpolation: docs/aircraft.md); default cases/schedules/pitch_up.json")
    parser.add_argument("--aero", choices=("gk", "quasistatic", "none"), default="gk", help="aerodynamic model")
    parser.add_argument("--gravity", type=GRAVITY, default=None, help="gravity (m/s^2, 0..100), overrides the case file")
    parser.add_argument("--speed", type=SPEED, default=15.0, help="initial airspeed V0 (m/s, > 0), default 15")
    parser.add_argument("--step-ms", type=STEP_MS, default=1.0, help="time step (ms, 0..1000), default 1")
    parser.add_argument("--untrimmed", action="store_true",
                        help="start wings level at pitch 0 with the schedule's first controls instead of "
                             "the level-flight trim (which is an error when it fails)")
    track = parser.add_argument_group("closed loop (docs/tracking.md)")
    track.add_argument("--track", default=None, metavar="DESIGN",
                       help="fly a design closed loop: a solution.npz of gkflight cobra or a saved gains.npz")
    track.add_argument("--reference", choices=REFERENCE_KINDS, default="flight",
                       help="what a design is tracked along: flight, its flight at this step (default); design, its "
                            "own states at this step (for a manoeuvre whose finer-step flight drifts off the design)")
    track.add_argument("--hold-s", type=HOLD, default=3.0, help="LQR hold at the final trim after the manoeuvre (s)")
    track.add_argument("--controller-period-ms", type=STEP_MS, default=None,
                       help="controller period (ms, a multiple of --step-ms); default the design's step")
    track.add_argument("--noise", default=None, metavar="FILE",
                       help='measurement noise, JSON {"omega": 0.01, "v": 0.1, ...}: standard deviation per state '
                            "group r, q, v, omega, p or state name (SI units); default exact")
    track.add_argument("--delay-periods", type=DELAY, default=0, help="measurement delay (controller periods)")
    track.add_argument("--noise-seed", type=int, default=0, help="seed of the measurement noise")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--compile", dest="compile", action="store_const", const=True, default=None,
                       help="C-compile the rollout (cached); default: only for runs of 20,000 steps or more "
                            "(always with --track)")
    group.add_argument("--no-compile", dest="compile", action="store_const", const=False,
                       help="never compile (CasADi virtual machine)")


def run_simulation(out_dir=None, aircraft_file=None, duration=3.0, schedule_file=None, aero="gk",
                   gravity=None, speed=15.0, h=1e-3, compile=None, quiet=True, untrimmed=False,
                   overwrite=False, track=None, hold_s=3.0, controller_period_s=None, noise_file=None,
                   delay_periods=0, noise_seed=0, reference="flight") -> SimulationResult:
    """Run the study; write outputs into ``out_dir`` if given.  Returns a SimulationResult.

    ``compile`` None: compile (once, then cached) only for >= 20,000 steps (always with ``track``).
    ``track``: a design or gains file flown closed loop (module docstring; ``duration``, ``speed``,
    ``schedule_file`` and ``untrimmed`` unused), then ``hold_s`` seconds of hold; the sensing
    options as ``dynamics.controller.sensing_from_spec``; ``reference`` (REFERENCE_KINDS): a design
    tracked along its flight at ``h`` or along its own states (``design_reference.load_design``).
    ValueError for an argument out of range, or when no level-flight trim within the
    controls' limits exists at ``speed`` (unless ``untrimmed``).  ``out_dir`` follows the
    output-folder contract (:func:`gkflight.cases.studies.run_folder.output_folder`).
    """
    DURATION.check("duration", duration)
    SPEED.check("speed", speed)
    STEP_MS.check("step (h in ms)", h * 1e3)
    if gravity is not None:
        GRAVITY.check("gravity", gravity)
    tracking = None
    if track is not None:
        from gkflight.ocp.design_reference import REFERENCE_KINDS

        HOLD.check("hold_s", hold_s)
        if reference not in REFERENCE_KINDS:
            raise ValueError(f"reference must be one of {', '.join(REFERENCE_KINDS)}, got {reference!r}")
        DELAY.check("delay_periods", delay_periods)
        tracking = dict(track=track, hold_s=hold_s, period_s=controller_period_s, noise_file=noise_file,
                        delay_periods=delay_periods, seed=noise_seed, reference=reference)
    if out_dir is None:
        return _run_simulation(None, aircraft_file, duration, schedule_file, aero, gravity, speed, h,
                               compile, quiet, untrimmed, tracking)
    with output_folder(out_dir, COMMAND, overwrite=overwrite) as out:
        result = _run_simulation(out, aircraft_file, duration, schedule_file, aero, gravity, speed, h,
                                 compile, quiet, untrimmed, tracking)
    return replace(result, files=moved(result.files, out, out_dir))


def trimmed_start(aircraft, speed, first, schedule_path, untrimmed=False):
    """(x0, trim controls, start description) of a flight of the schedule ``schedule_path`` whose
    controls at t = 0 are ``first``: the level-flight trim at ``speed`` with those wing angles, checked
    against the controls' limits (ValueError), or with ``untrimmed`` wings level at pitch 0."""
    from gkflight.dynamics.aircraft import CONTROLS
    from gkflight.ocp.trim import level_flight_start
    from gkflight.dynamics.schedule import check_control_limits

    if untrimmed:
        trim = CONTROLS.pack(angles=first[CONTROLS.angles])
        return aircraft.level_flight_state(speed, control=trim), trim, "untrimmed, wings level, pitch 0"
    sweep, dihedral, incidence = first[CONTROLS.angles][:3]
    where = f"level-flight trim at {speed:g} m/s (wing angles of {schedule_path.name} at t = 0)"
    try:
        x0, trim = level_flight_start(aircraft, speed, sweep=sweep, dihedral=dihedral, incidence=incidence)
    except ValueError as error:
        raise ValueError(f"{where}: {error}; pass untrimmed=True to start untrimmed") from None
    try:
        check_control_limits(aircraft, trim[None, :], np.zeros(1), where)
    except ValueError as error:
        raise ValueError(f"{error}: no steady level flight within the limits; "
                         "pass untrimmed=True to start untrimmed") from None
    return x0, trim, "level flight"


def _open_loop_setup(aircraft, schedule_file, speed, untrimmed) -> tuple:
    """(x0, schedule, summary fields) of the open-loop flight from the level trim at ``speed``."""
    from gkflight.dynamics.aircraft import CONTROLS
    from gkflight.dynamics.schedule import ControlSchedule

    schedule_path = Path(schedule_file) if schedule_file else DEFAULT_SCHEDULE
    first = ControlSchedule.load(schedule_path).sample([0.0])[0]
    x0, trim, start = trimmed_start(aircraft, speed, first, schedule_path, untrimmed)
    # controls absent from the schedule hold the level-flight values
    schedule = ControlSchedule.load(schedule_path, defaults={
        name: float(trim[CONTROLS.index(name)]) for name in ("throttle", "elevator", "rudder")})
    fields = {"schedule_file": str(schedule_path), "schedule_interpolation": schedule.interpolation,
              "initial_speed_m_s": speed, "start": start,
              "level_flight_controls": {"throttle": float(trim[CONTROLS.throttle]),
                                        "elevator_deg": float(np.degrees(trim[CONTROLS.elevator]))}}
    return x0, schedule, fields


def _tracked_setup(aircraft, tracking, compile) -> tuple:
    """(x0, controller, gains, duration, summary fields) of a closed-loop flight of ``tracking``."""
    from gkflight.dynamics.controller import load_noise_spec, sensing_from_spec
    from gkflight.ocp.tracking import gains_from_file

    gains = gains_from_file(aircraft, tracking["track"], tracking["period_s"], compile=compile,
                            reference=tracking["reference"])
    noise_file = tracking["noise_file"]
    try:
        noise = None if noise_file is None else load_noise_spec(noise_file)
        sensing = sensing_from_spec(aircraft.state_layout, noise, tracking["delay_periods"], tracking["seed"])
    except ValueError as error:
        raise ValueError(str(error) if str(noise_file) in str(error) else f"{noise_file}: {error}") from None
    controller = gains.controller(aircraft, sensing)
    x0 = gains.reference_states[0]
    manoeuvre_s = (gains.reference_states.shape[0] - 1) * aircraft.h
    fields = {"track": str(tracking["track"]), "reference": tracking["reference"],
              "initial_speed_m_s": float(np.linalg.norm(x0[aircraft.state_layout.v])),
              "start": "the design's trimmed start", "manoeuvre_s": manoeuvre_s, "hold_s": tracking["hold_s"],
              "controller_period_s": gains.period_s, "sensing": dataclasses.asdict(sensing),
              "weights": gains.weights.as_dict()}
    return x0, controller, gains, manoeuvre_s + tracking["hold_s"], fields


def _run_simulation(out, aircraft_file, duration, schedule_file, aero, gravity, speed, h, compile, quiet,
                    untrimmed, tracking=None) -> SimulationResult:
    from gkflight.dynamics import simulate as sim
    from gkflight.dynamics.aircraft import build_aircraft
    from gkflight.dynamics.airframe import load_aircraft
    from gkflight.dynamics.quaternion import DOWN

    config = aircraft_file if hasattr(aircraft_file, "wing") else load_aircraft(
        DEFAULT_AIRCRAFT if aircraft_file is None else aircraft_file)      # a file or an AircraftConfig
    aircraft = build_aircraft(config, aero=aero, h=h, gravity=gravity)
    controller = schedule = None
    if tracking is None:
        x0, schedule, fields = _open_loop_setup(aircraft, schedule_file, speed, untrimmed)
        if compile is None:
            compile = duration / h >= 20000
    else:
        compile = True if compile is None else compile
        x0, controller, gains, duration, fields = _tracked_setup(aircraft, tracking, compile)
    kernel_s = _prepared_kernel_s(aircraft, compile)
    wall_start = time.perf_counter()
    failure = None
    try:
        trajectory = sim.simulate(aircraft, x0, schedule, duration, compile=compile, progress=not quiet,
                                  controller=controller)
    except (sim.SimulationError, sim.SimulationInterrupted) as error:
        trajectory, failure = error.trajectory, error
    wall = time.perf_counter() - wall_start
    tr = trajectory
    excursions = sim.alpha_range_excursions(tr, aircraft.strip_aerofoils)
    final = {"t": tr.t[-1], "r": tr.r[-1], "q": tr.q[-1], "euler_deg": tr.euler_deg[-1],
             "v_half": tr.v_half[-1] if tr.steps else tr.v[-1], "omega_half": tr.omega_half[-1] if tr.steps else tr.omega[-1],
             "speed": float(np.linalg.norm(tr.v_half[-1])) if tr.steps else float(np.linalg.norm(tr.v[-1]))}
    if tracking is None:
        fields["level_flight_controls"]["pitch_deg"] = float(tr.pitch_deg[0])
    summary = {
        "study": COMMAND, "aircraft": config.name, "aircraft_file": config.source,
        **{k: fields.pop(k) for k in ("schedule_file", "schedule_interpolation", "track") if k in fields},
        "aero": aero, "h_s": h, "duration_s": duration, "steps": tr.steps, "strips": aircraft.n_strips,
        "gravity_m_s2": aircraft.config.environment.gravity_m_s2,
        **{k: fields.pop(k) for k in ("initial_speed_m_s", "start", "level_flight_controls") if k in fields},
        "final_state": final,
        "min_pitch_deg": float(tr.pitch_deg.min()), "max_pitch_deg": float(tr.pitch_deg.max()),
        "altitude_change_m": float(tr.r[0, DOWN] - tr.r[-1, DOWN]),
        "max_abs_alpha_deg": float(np.degrees(np.abs(tr.alpha)).max()) if tr.steps else 0.0,
        "alpha_range_excursions": {
            "total": sum(e.count for e in excursions),
            "strips": {e.strip: {"section": e.section, "valid_alpha_deg": list(e.valid_alpha_deg),
                                 "count": e.count, "steps_outside": e.steps_outside,
                                 "first_time_s": e.first_time_s, "first_alpha_deg": e.first_alpha_deg}
                       for e in excursions}},
        "wall_time_s": wall, "steps_per_s": tr.steps / max(wall, 1e-12), "compiled": bool(compile),
        "kernel_build_s": kernel_s,
        "failed": isinstance(failure, sim.SimulationError),
        "interrupted": isinstance(failure, sim.SimulationInterrupted),
        "failure": str(failure) if failure is not None else None,
    }
    files = {}
    if tracking is not None:
        summary["tracking"] = fields | _tracking_summary(tr, controller, fields["manoeuvre_s"])
    if out is not None:
        files = _write_outputs(out, tr, aircraft, summary, controller, None if tracking is None else gains)
    if not quiet:
        print(f"simulate: {config.name}, aero={aero}, {tr.steps} steps of {h * 1e3:g} ms "
              f"in {wall:.2f} s ({summary['steps_per_s']:,.0f} steps/s"
              + (f"; kernel built or loaded in {kernel_s:.1f} s before" if compile else "") + ")")
        print(f"  pitch {summary['min_pitch_deg']:.1f} .. {summary['max_pitch_deg']:.1f} deg, "
              f"altitude change {summary['altitude_change_m']:+.2f} m, final speed {final['speed']:.2f} m/s")
        if tracking is not None:
            t = summary["tracking"]
            print(f"  closed loop: pitch error to the reference <= {t['max_pitch_error_deg']:.2f} deg; hold: pitch "
                  f"within {t['hold_max_pitch_deviation_deg']:.2f} deg of trim, |flight path| <= "
                  f"{t['hold_max_abs_flight_path_deg']:.2f} deg")
        if excursions:
            print(f"  alpha outside the sections' valid range: {summary['alpha_range_excursions']['total']} "
                  f"excursion(s) on {len(excursions)} strip(s)")
    if failure is not None:
        raise failure
    return SimulationResult(tr, summary, files, aircraft)


def _prepared_kernel_s(aircraft, compile) -> float:
    """Seconds to build (or load from the cache) the fast kernel before the flight's clock starts,
    so that the flight's steps/s is its own."""
    start = time.perf_counter()
    if compile:
        from gkflight.dynamics.fast_rollout import fast_kernel

        fast_kernel(aircraft)
    return time.perf_counter() - start


def _tracking_summary(trajectory, controller, hold_start_s) -> dict:
    from gkflight.cases.studies.tracking_plots import tracking_metrics
    from gkflight.dynamics.aircraft import CONTROLS

    metrics = tracking_metrics(trajectory, controller, hold_start_s)
    for name in ("error_steps", "pitch_error_deg"):
        metrics.pop(name)
    metrics["saturated_s"] = dict(zip(CONTROLS.names, metrics["saturated_s"]))
    return metrics


def _write_outputs(out, tr, aircraft, summary, controller, gains) -> dict:
    files = {"trajectory": tr.save_npz(out / "trajectory.npz")}
    use_headless_backend()
    if tr.steps >= 2:
        from gkflight.cases.studies.flight_plots import plot_trajectory

        for name, figure in plot_trajectory(tr, aircraft).items():
            files[name] = save_figure(figure, out / f"{name}.png")
    if controller is not None:
        from gkflight.cases.studies.tracking_plots import plot_control_usage, plot_tracking_error, tracking_metrics

        hold_start = summary["tracking"]["manoeuvre_s"]
        metrics = tracking_metrics(tr, controller, hold_start)
        files["gains"] = gains.save_npz(out / "gains.npz")
        files["tracking_error"] = save_figure(plot_tracking_error(
            {"closed loop": (metrics["error_steps"] * tr.h, metrics["pitch_error_deg"])}, hold_start),
            out / "tracking_error.png")
        files["control_usage"] = save_figure(plot_control_usage(tr.t, tr.controls, controller.limits,
                                                                metrics["saturated_s"]), out / "control_usage.png")
    if tr.steps >= 1:
        from gkflight.cases.studies.replay import write_replay

        files.update(write_replay(tr, aircraft, out, labels=[f"{summary['aircraft']}, {summary['aero']}"],
                                  failed=[summary["failed"]], acmi=True))
    files["summary"] = write_json(out / "summary.json", summary)
    from gkflight.cases.studies.report import write_index

    files["index"] = write_index(out)
    return files


def run(args) -> int:
    from gkflight.dynamics.simulate import AlphaRangeWarning

    caught = []
    try:
        with warnings.catch_warnings(record=args.quiet) as recorded:
            caught = recorded if args.quiet else []
            run_simulation(out_dir=args.out, aircraft_file=args.aircraft, duration=args.duration,
                           schedule_file=args.schedule, aero=args.aero, gravity=args.gravity, speed=args.speed,
                           h=args.step_ms * 1e-3, compile=args.compile, quiet=args.quiet,
                           untrimmed=args.untrimmed, track=args.track, hold_s=args.hold_s,
                           controller_period_s=None if args.controller_period_ms is None
                           else args.controller_period_ms * 1e-3, noise_file=args.noise,
                           delay_periods=args.delay_periods, noise_seed=args.noise_seed, reference=args.reference)
    finally:  # --quiet: one line for the alpha-range warnings instead of one per strip
        strips = [w for w in caught if issubclass(w.category, AlphaRangeWarning)]
        for other in (w for w in caught if not issubclass(w.category, AlphaRangeWarning)):
            warnings.warn_explicit(other.message, other.category, other.filename, other.lineno)
        if strips:
            print(f"gkflight simulate: warning: alpha left the sections' valid range on {len(strips)} strip(s); "
                  "see alpha_range_excursions in summary.json", file=sys.stderr)
    return 0
