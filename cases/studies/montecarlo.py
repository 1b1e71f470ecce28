"""Study ``gkflight montecarlo``: how often does a designed manoeuvre survive the real aircraft?

    gkflight montecarlo --schedule FILE --runs N [--dispersions FILE] [--workers W | --scheduler ADDRESS]
                        [--aircraft FILE] [--aero gk|quasistatic] [--speed V0] [--duration T]
                        [--step-ms H] [--seed S] --out DIR

Flies the control schedule (e.g. ``schedule.csv`` of ``gkflight cobra``) open loop, exactly as
designed (no tracker), from trimmed level flight at ``--speed``, on ``--runs`` dispersed
aircraft and starts (dispersion file: docs/campaigns.md), plus the nominal case.  A case
succeeds by the criterion the cobra designer guarantees at 1 ms (maximum pitch >= 85 deg,
final pitch within 10 deg of the trim's, final flight-path angle >= -10 deg; ``--success-*``).
Cases run on the campaign engine (``gkflight.cases.campaigns``): a LocalCluster of one worker
process per core by default, ``--workers 0`` in-process, ``--scheduler`` an existing dask
cluster.  Resumable: every case is stored as ``cases/<key>.npz`` when it finishes, and a
rerun into the same folder computes only the missing ones (a larger ``--runs`` extends the
campaign).  Writes ``summary.json`` (success rate with its 95% interval, statistics of
altitude change, maximum pitch, final speed, maximum conservative wingtip k), ``cases.csv``
(one row per case: draw and metrics), ``histograms.png`` and ``fan.png``.  The Python entry
point is :func:`run_montecarlo`.

    gkflight montecarlo --closed-loop --design FILE --runs N [--hold-s 3] [--controller-period-ms T]
                        [--noise FILE] [--delay-periods D] ... --out DIR

flies the design (a ``solution.npz`` of ``gkflight cobra``, or a saved ``gains.npz``) on the
same dispersed cases twice: open loop (its controls, then the hold trim's) and closed loop (the
time-varying LQR tracker of ``ocp.tracking``, computed once from the nominal design and sent to
each worker once), each followed by a hold of ``--hold-s`` seconds at the final trim
(``cases/studies/closed_loop_campaign.py``).
"""
from __future__ import annotations

import csv
import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from gkflight.cases.studies.arguments import Range, count
from gkflight.cases.studies.report import write_index
from gkflight.cases.studies.run_folder import output_folder, save_figure, use_headless_backend, write_json
from gkflight.cases.studies.simulate import ARGUMENT_FLAGS  # its trim errors, shown as gkflight simulate shows them
from gkflight.cases.studies.simulate import DURATION, SPEED, STEP_MS  # the same ranges as gkflight simulate

__all__ = ["COMMAND", "HELP", "RESUMABLE", "ENGINE_OPTIONS", "ARGUMENT_FLAGS", "METRICS", "RUNS", "WORKERS", "COMPILE_MIN_STEPS",
           "MonteCarloResult", "add_arguments", "dispersion_spec", "build_cases", "wilson_interval", "statistics",
           "write_cases_csv", "plot_histograms",
           "plot_fan", "run_montecarlo", "run"]

COMMAND = "montecarlo"
HELP = "Monte Carlo of a control schedule flown open loop on dispersed aircraft (dask.distributed engine)"
RESUMABLE = True
#: options that do not change what the cases are (a rerun may change them and still resume)
ENGINE_OPTIONS = ("workers", "scheduler", "runs")
METRICS = ("altitude_change_m", "max_pitch_deg", "final_speed_m_s", "max_wingtip_k",
           "final_pitch_deg", "final_flight_path_deg", "min_altitude_change_m")
RUNS = count(1)
WORKERS = count(0)
COMPILE_MIN_STEPS = 100_000   # compile the rollout when the campaign flies at least this many steps
HOLD = Range(0.0, 600.0, unit="s")
HOLD_TOL = Range(0.0, 180.0, low_open=True, unit="deg")


@dataclass(frozen=True)
class MonteCarloResult:
    summary: dict
    cases: tuple
    results: tuple
    nominal: dict
    files: dict


def add_arguments(parser) -> None:
    parser.add_argument("--schedule", default=None,
                        help="control schedule (JSON/CSV), e.g. a designed cobra's schedule.csv (open loop; "
                             "required unless --closed-loop)")
    parser.add_argument("--runs", type=RUNS, default=100, help="number of dispersed cases (default 100)")
    parser.add_argument("--dispersions", default=None,
                        help="dispersion file (JSON, docs/campaigns.md); default cases/dispersions/default.json")
    engine = parser.add_mutually_exclusive_group()
    engine.add_argument("--workers", type=WORKERS, default=None,
                        help="local worker processes (default one per core; 0: serial, in-process)")
    engine.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="address of a running dask scheduler (tcp://host:8786) instead of a local cluster")
    parser.add_argument("--aircraft", default=None, help="aircraft case file (TOML); default cases/aircraft/default.toml")
    parser.add_argument("--aero", choices=("gk", "quasistatic"), default="gk", help="aerodynamic model")
    parser.add_argument("--speed", type=SPEED, default=15.0, help="trim airspeed of the start (m/s), default 15")
    parser.add_argument("--duration", type=DURATION, default=None,
                        help="flight time (s); default the schedule's last time")
    parser.add_argument("--step-ms", type=STEP_MS, default=1.0, help="time step (ms), default 1")
    parser.add_argument("--seed", type=int, default=1, help="campaign seed (case i draws from SeedSequence([seed, i]))")
    parser.add_argument("--success-min-pitch-deg", type=float, default=85.0, help="success: maximum pitch >= this")
    parser.add_argument("--success-final-pitch-tol-deg", type=float, default=10.0,
                        help="success: |final pitch - trim pitch| <= this")
    parser.add_argument("--success-min-final-path-deg", type=float, default=-10.0,
                        help="success: final flight-path angle >= this")
    closed = parser.add_argument_group("closed loop (docs/tracking.md)")
    closed.add_argument("--closed-loop", action="store_true",
                        help="fly --design open and closed loop (time-varying LQR) on the same cases")
    closed.add_argument("--design", default=None, help="design solution.npz of gkflight cobra, or a saved gains.npz")
    closed.add_argument("--fly-design-controls", action="store_true",
                        help="--design of another strip count or aircraft: track this aircraft's own flight of its "
                             "controls (no design check)")
    closed.add_argument("--hold-s", type=HOLD, default=3.0, help="hold at the final trim after the manoeuvre (s), default 3")
    closed.add_argument("--hold-tol-deg", type=HOLD_TOL, default=5.0,
                        help="success: pitch within this of the hold trim's and flight path within it of level "
                             "through the hold (deg), default 5")
    closed.add_argument("--controller-period-ms", type=STEP_MS, default=None,
                        help="controller period (ms, a multiple of --step-ms); default the design's step")
    closed.add_argument("--noise", default=None,
                        help='measurement noise (JSON {"omega": 0.01, "v": 0.1, ...}: standard deviation per '
                             "state group r, q, v, omega, p or state name, SI units); default exact")
    closed.add_argument("--delay-periods", type=WORKERS, default=0, help="measurement delay (controller periods)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--compile", dest="compile", action="store_const", const=True, default=None,
                       help="C-compile the rollout (once per worker, cached); default: campaigns of "
                            f">= {COMPILE_MIN_STEPS:,} steps")
    group.add_argument("--no-compile", dest="compile", action="store_const", const=False, help="never compile")


def dispersion_spec(path, wing_section):
    """The DispersionSpec of a file (None: cases/dispersions/default.json), or ``path`` if it is one."""
    from gkflight.cases.campaigns.dispersions import DEFAULT_DISPERSIONS, DispersionSpec, load_dispersions

    if isinstance(path, DispersionSpec):
        return path
    return load_dispersions(DEFAULT_DISPERSIONS if path is None else path, wing_section)


def build_cases(aircraft_file=None, schedule_file=None, dispersions_file=None, runs=100, aero="gk", speed=15.0,
                duration=None, h=1e-3, seed=1, criterion=None, compile=None, record_every=None):
    """(nominal case, dispersed cases, aircraft, spec): everything a campaign needs, built on
    the client (the nominal trim once; every case a self-contained FlightCase)."""
    from gkflight.cases.campaigns.flight import FlightCase, SuccessCriterion, nominal_start
    from gkflight.cases.paths import DEFAULT_AIRCRAFT
    from gkflight.dynamics.aircraft import CONTROLS, build_aircraft
    from gkflight.dynamics.airframe import load_aircraft
    from gkflight.dynamics.schedule import ControlSchedule, check_control_limits, node_controls

    config = aircraft_file if hasattr(aircraft_file, "wing") else load_aircraft(
        DEFAULT_AIRCRAFT if aircraft_file is None else aircraft_file)   # a file or an AircraftConfig
    config = config.replace(source=Path(config.source).name)   # the hash holds the content, not the path
    spec = dispersion_spec(dispersions_file, config.wing.aerofoil)
    aircraft = build_aircraft(config, aero=aero, h=h)
    schedule_path = Path(schedule_file)
    start = nominal_start(aircraft, speed, ControlSchedule.load(schedule_path), schedule_path.name)
    schedule = ControlSchedule.load(schedule_path, defaults={
        name: start.control[CONTROLS.index(name)] for name in ("throttle", "elevator", "rudder")})
    schedule = replace(schedule, source=schedule_path.name)
    duration = float(schedule.time_s[-1]) if duration is None else float(duration)
    DURATION.check("duration", duration)
    n_steps = int(round(duration / h))
    check_control_limits(aircraft, node_controls(schedule, n_steps, h), h * (np.arange(n_steps + 3) - 1),
                         schedule_path.name)
    if compile is None:
        compile = runs * n_steps >= COMPILE_MIN_STEPS
    record_every = max(1, int(round(0.01 / h))) if record_every is None else int(record_every)
    criterion = criterion or SuccessCriterion()
    common = dict(aircraft=config, aero=aero, h=float(h), duration_s=duration, schedule=schedule, start=start,
                  seed=int(seed), criterion=criterion, compile=bool(compile), record_every=record_every,
                  gust_shape=spec.gust_shape)
    nominal = FlightCase(draw=spec.nominal(), index=-1, **common)
    cases = tuple(FlightCase(draw=spec.draw(seed, i), index=i, **common) for i in range(int(runs)))
    return nominal, cases, aircraft, spec


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple:
    """95% Wilson score interval of a success rate."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def statistics(values) -> dict:
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return {"n": 0}
    p5, p50, p95 = np.percentile(values, [5, 50, 95])
    return {"n": int(values.size), "mean": float(values.mean()), "std": float(values.std(ddof=1)) if values.size > 1 else 0.0,
            "min": float(values.min()), "p5": float(p5), "median": float(p50), "p95": float(p95), "max": float(values.max())}


def write_cases_csv(path, cases, results):
    draw_columns = sorted({name for case in cases for name in case.draw.columns()})
    header = ["index", "key", "seed", "success", "failed"] + list(METRICS) + draw_columns + ["failure"]
    with open(path, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        for case, result in zip(cases, results):
            draws = case.draw.columns()
            writer.writerow([case.index, case.key, case.seed, int(bool(result["success"])), int(bool(result["failed"]))]
                            + [repr(float(result[m])) for m in METRICS]
                            + [repr(float(draws.get(name, 0.0))) for name in draw_columns] + [result["failure"]])
    return Path(path)


def plot_histograms(results, nominal):
    import matplotlib.pyplot as plt

    labels = {"altitude_change_m": "altitude change (m)", "max_pitch_deg": "maximum pitch (deg)",
              "final_speed_m_s": "final speed (m/s)", "max_wingtip_k": "max conservative wingtip k (99%)"}
    figure, axes = plt.subplots(2, 2, figsize=(10, 7))
    for ax, (name, label) in zip(axes.ravel(), labels.items()):
        values = np.array([r[name] for r in results], float)
        ok = np.array([bool(r["success"]) for r in results])
        finite = np.isfinite(values)
        bins = np.histogram_bin_edges(values[finite], bins=min(30, max(5, finite.sum() // 5))) if finite.any() else 10
        ax.hist([values[finite & ok], values[finite & ~ok]], bins=bins, stacked=True, color=["tab:blue", "tab:red"],
                label=["success", "failure"])
        ax.axvline(nominal[name], color="k", lw=1.5, label="nominal")
        if name == "max_wingtip_k":
            ax.axvline(0.70, color="k", ls="--", lw=1, label="model limit k = 0.70")
        ax.set_xlabel(label)
        ax.set_ylabel("cases")
    axes[0, 0].legend(fontsize=8)
    figure.tight_layout()
    return figure


def plot_fan(results, nominal):
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(14, 4))
    for r in results:
        colour = "tab:blue" if r["success"] else "tab:red"
        axes[0].plot(r["north_m"], r["altitude_m"] - r["altitude_m"][0], color=colour, lw=0.5, alpha=0.4)
        axes[1].plot(r["t"], r["pitch_deg"], color=colour, lw=0.5, alpha=0.4)
        axes[2].plot(r["t"], r["speed_m_s"], color=colour, lw=0.5, alpha=0.4)
    axes[0].plot(nominal["north_m"], nominal["altitude_m"] - nominal["altitude_m"][0], "k", lw=1.5, label="nominal")
    axes[1].plot(nominal["t"], nominal["pitch_deg"], "k", lw=1.5)
    axes[2].plot(nominal["t"], nominal["speed_m_s"], "k", lw=1.5)
    axes[0].set(xlabel="north (m)", ylabel="altitude change (m)", title="trajectories (blue success, red failure)")
    axes[1].set(xlabel="t (s)", ylabel="pitch (deg)")
    axes[2].set(xlabel="t (s)", ylabel="speed (m/s)")
    axes[0].legend(fontsize=8)
    figure.tight_layout()
    return figure


def run_montecarlo(out_dir, schedule_file, runs=100, dispersions_file=None, workers=None, scheduler=None,
                   aircraft_file=None, aero="gk", speed=15.0, duration=None, h=1e-3, seed=1, criterion=None,
                   compile=None, quiet=True, overwrite=False, executor=None) -> MonteCarloResult:
    """Run the study into ``out_dir`` (resumable, in place).  ``executor`` (an engine executor)
    overrides ``workers``/``scheduler``.  Returns a MonteCarloResult."""
    from gkflight.cases.campaigns.engine import CaseStore, content_hash, make_executor, run_campaign
    from gkflight.cases.campaigns.flight import fly_case

    RUNS.check("runs", runs)
    SPEED.check("speed", speed)
    STEP_MS.check("step (h in ms)", h * 1e3)
    inputs = {"schedule": str(schedule_file), "aero": aero,
              "dispersions": None if dispersions_file is None else str(dispersions_file),
              "aircraft": content_hash(aircraft_file) if hasattr(aircraft_file, "wing") else (
                  None if aircraft_file is None else str(aircraft_file)),
              "speed": speed, "duration": duration, "step_ms": h * 1e3, "seed": seed,
              "criterion": None if criterion is None else asdict(criterion), "compile": compile}
    with output_folder(out_dir, COMMAND, overwrite=overwrite, resumable=True, inputs=inputs) as out:
        wall_start = time.perf_counter()
        nominal_case, cases, aircraft, spec = build_cases(aircraft_file, schedule_file, dispersions_file, runs, aero,
                                                          speed, duration, h, seed, criterion, compile)
        store = CaseStore(out / "cases")
        own = executor is None
        executor = make_executor(workers, scheduler, quiet=True) if own else executor
        try:
            if not quiet:
                print(f"montecarlo: {len(cases)} cases + nominal, {aircraft.n_strips} strips, {aero}, "
                      f"{nominal_case.duration_s:g} s at h = {h * 1e3:g} ms, compiled: {nominal_case.compile}; "
                      f"engine: {executor.describe()}")
            run = run_campaign((nominal_case,) + cases, fly_case, store, executor, progress=not quiet,
                               label="montecarlo")
            engine = executor.describe()
        finally:
            if own:
                executor.close()
        nominal, results = run.results[0], run.results[1:]
        successes = sum(bool(r["success"]) for r in results)
        wall = time.perf_counter() - wall_start
        summary = {
            "study": COMMAND, "aircraft": aircraft.config.name, "schedule_file": str(schedule_file),
            "dispersions_file": str(dispersions_file) if dispersions_file else "cases/dispersions/default.json",
            "dispersions": {name: asdict(d) for name, d in spec.distributions},
            "open_loop": "the schedule is flown as designed, no tracker (a closed-loop tracker is future work)",
            "aero": aero, "h_s": h, "duration_s": nominal_case.duration_s, "strips": aircraft.n_strips,
            "speed_m_s": speed, "seed": seed, "runs": len(cases), "compiled": nominal_case.compile,
            "kernel": "parametric step: one kernel for every case, the dispersions as its parameter and wind inputs",
            "criterion": asdict(nominal_case.criterion), "pitch_definition":
                "angle of the body x axis above the horizon in the north-down plane (passes 90 deg)",
            "success_count": successes, "success_rate": successes / len(cases),
            "success_rate_95": list(wilson_interval(successes, len(cases))),
            "failed_steps": sum(bool(r["failed"]) for r in results),
            "statistics": {m: statistics([r[m] for r in results]) for m in METRICS},
            "nominal": {m: nominal[m] for m in METRICS} | {"success": bool(nominal["success"]),
                                                            "failed": bool(nominal["failed"])},
            "engine": engine, "computed": run.computed, "reused": run.reused,
            "campaign_wall_time_s": run.wall_time_s, "wall_time_s": wall,
            "cases_per_minute": 60 * run.computed / run.wall_time_s if run.computed and run.wall_time_s > 0 else None,
        }
        files = {"cases_csv": write_cases_csv(out / "cases.csv", (nominal_case,) + cases, run.results)}
        use_headless_backend()
        files["histograms"] = save_figure(plot_histograms(results, nominal), out / "histograms.png")
        files["fan"] = save_figure(plot_fan(results, nominal), out / "fan.png")
        files["replay"] = _write_fan_replay(out, aircraft, nominal_case, cases, run.results)
        files["summary"] = write_json(out / "summary.json", summary)
        files["index"] = write_index(out)
    if not quiet:
        low, high = summary["success_rate_95"]
        alt = summary["statistics"]["altitude_change_m"]
        print(f"montecarlo: success {successes}/{len(cases)} = {summary['success_rate']:.1%} "
              f"(95% {low:.1%}..{high:.1%}); altitude change median {alt.get('median', float('nan')):+.2f} m, "
              f"5th percentile {alt.get('p5', float('nan')):+.2f} m; {run.computed} computed, {run.reused} reused")
    return MonteCarloResult(summary, (nominal_case,) + cases, run.results, nominal, files)


def _write_fan_replay(out, aircraft, nominal_case, cases, results):
    """replay.html of the campaign: every flown case's path, the failed ones marked, the strips of
    the nominal flight coloured (the fan's file size).  A case that never flew (an unphysical
    draw: no state at all) has no path to show; ``cases.csv`` gives its reason."""
    from gkflight.cases.studies.flight_frames import case_frames
    from gkflight.cases.studies.replay import write_replay

    frames = [case_frames(r, aircraft.state_layout, case.schedule, label="nominal" if case.index < 0 else None,
                          gravity=aircraft.config.environment.gravity_m_s2)
              for case, r in zip((nominal_case,) + tuple(cases), results) if np.isfinite(r["states"][0]).all()]
    return write_replay(frames, aircraft, out, separation_tracks=1)["replay"]


def run(args) -> int:
    from gkflight.cases.campaigns.flight import SuccessCriterion

    criterion = SuccessCriterion(args.success_min_pitch_deg, args.success_final_pitch_tol_deg,
                                 args.success_min_final_path_deg)
    if args.closed_loop:
        from gkflight.cases.studies.closed_loop_campaign import run_closed_loop_montecarlo

        if args.design is None:
            raise ValueError("montecarlo --closed-loop needs --design (a solution.npz or gains.npz)")
        run_closed_loop_montecarlo(
            args.out, args.design, runs=args.runs, dispersions_file=args.dispersions, workers=args.workers,
            scheduler=args.scheduler, aircraft_file=args.aircraft, aero=args.aero, h=args.step_ms * 1e-3,
            seed=args.seed, criterion=None if criterion == SuccessCriterion() else criterion, compile=args.compile,
            hold_s=args.hold_s, hold_tol_deg=args.hold_tol_deg,
            period_s=None if args.controller_period_ms is None else args.controller_period_ms * 1e-3,
            noise_file=args.noise, delay_periods=args.delay_periods, quiet=args.quiet,
            design_check=not args.fly_design_controls)
        return 0
    if args.schedule is None:
        raise ValueError("montecarlo needs --schedule (open loop), or --closed-loop with --design")
    run_montecarlo(args.out, args.schedule, runs=args.runs, dispersions_file=args.dispersions, workers=args.workers,
                   scheduler=args.scheduler, aircraft_file=args.aircraft, aero=args.aero, speed=args.speed,
                   duration=args.duration, h=args.step_ms * 1e-3, seed=args.seed,
                   criterion=None if criterion == SuccessCriterion() else criterion, compile=args.compile,
                   quiet=args.quiet)
    return 0
