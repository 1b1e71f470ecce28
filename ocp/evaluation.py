"""Evaluating a cobra design: its own trajectory, the replay at the OCP's step, the 1 ms flight,
flight numbers, the wingtip spectrum and the GK/quasistatic comparison (docs/ocp.md).

The designed controls become a Hermite schedule through the interval nodes
(:func:`design_schedule`), flown by the simulator exactly as ``gkflight simulate --schedule``
does: at the OCP's step from the OCP's start (its states to round-off, :func:`evaluate_design`)
and at 1 ms on the full aircraft from its own trim.  :func:`compare_gk_with_quasistatic` flies
both designs with both models (the seed's comparison).  Pitch and flight path are the spec
quantities the events use (:func:`flight_angle_deg`): correct in 3-D, the pitch of symmetric
flight beyond 90 deg.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gkflight.dynamics.aircraft import Aircraft, StateLayout
from gkflight.dynamics.layouts import BASE_STATE_NAMES
from gkflight.dynamics.quaternion import DOWN
from gkflight.dynamics.validity import wingtip_spectrum, wingtip_strip

from .cobra import CobraProblem
from .design_quantities import quantity_function
from .problem import ShootingSolution
from .trim import level_flight_start

__all__ = ["FAST_FLIGHTS", "SEPARATED_P", "DesignEvaluation", "actuator_numbers", "compare_designs",
           "compare_gk_with_quasistatic", "design_metrics", "design_schedule", "evaluate_design", "flight_angle_deg",
           "flight_numbers", "fly_designs", "fixed_point_residual", "fly_with_hold", "hold_numbers", "is_symmetric",
           "ocp_trajectory", "resimulate", "tip_separation", "trim_finish_numbers"]

#: p below which the wingtip section counts as separated (the seed's mechanism: delayed reattachment)
SEPARATED_P = 0.5
#: the 1 ms flights of the designs (thousands of steps of the full aircraft each) through the
#: compiled fast kernel (dynamics/fast_rollout.py; compiled once per model and h, then cached).
#: The replay at the OCP's step stays on the reference rollout, which the OCP's own defects are
#: measured against (``replay_error``).
FAST_FLIGHTS = True


# ----------------------------------------------------------------------------------------
# pitch and flight path
# ----------------------------------------------------------------------------------------
def flight_angle_deg(name: str, values, symmetric: bool = True) -> np.ndarray:
    """The ``name`` angle in degrees, "pitch" of attitudes (n, 4) or "flight_path" of inertial
    velocities (n, 3), as the spec's events measure it (``design_quantities.quantity_function``):
    pitch 2 atan2(q2, q0) of symmetric flight (beyond 90 deg) when ``symmetric``, else the ZYX
    Euler pitch; flight path atan2(-v_down, |v_horizontal|) = asin(climb rate / speed), whatever
    the heading."""
    values = np.atleast_2d(np.asarray(values, float))
    base = np.zeros((len(BASE_STATE_NAMES), values.shape[0]))
    base[{"pitch": StateLayout.q, "flight_path": StateLayout.v}[name]] = values.T
    return np.array(quantity_function(name, symmetric).map(values.shape[0])(base)).ravel()


def is_symmetric(spec) -> bool:
    """True when the flight of ``spec`` is symmetric: a CobraSpec, or a ManoeuvreSpec without a
    rudder or per-wing channel (``ManoeuvreSpec.asymmetric``)."""
    return not getattr(spec, "asymmetric", False)


# ----------------------------------------------------------------------------------------
# the design's own trajectory and schedule
# ----------------------------------------------------------------------------------------
def ocp_trajectory(problem: CobraProblem, solution: ShootingSolution):
    """The OCP's own trajectory as the simulator's Trajectory (strip alpha, U of every interval
    from ``aircraft.interval``; alpha-dot as the step computes it)."""
    from gkflight.dynamics import simulate as sim
    from gkflight.dynamics.aerofoil import wrap_angle

    aircraft, X, C = problem.aircraft, problem.full_states(solution.states), solution.controls
    K = X.shape[0] - 1
    interval = aircraft.interval.map(K + 1)
    out = interval(x=X.T, c_prev=C[:K + 1].T, c=C[1:K + 2].T)     # intervals ending at x_0 .. x_K
    alpha, speed = np.array(out["alpha"]).T, np.array(out["U"]).T
    rate = wrap_angle(alpha[1:] - alpha[:-1]) / aircraft.h
    return sim.build_flight_trajectory(aircraft, X, C[1:K + 2], alpha[1:], speed[1:], rate)


def design_schedule(problem: CobraProblem, solution: ShootingSolution):
    """The designed controls as a Hermite ControlSchedule through the interval nodes (angles,
    rates, throttle, elevator): sampled at the OCP's steps it gives the OCP's node controls."""
    from gkflight.dynamics.schedule import ControlSchedule
    ms = problem.transcription
    nodes = ms.M * np.arange(ms.N + 1)
    return ControlSchedule.from_node_controls(ms.h * nodes, solution.controls[nodes + 1], "hermite",
                                              source="cobra design")


def resimulate(aircraft: Aircraft, x0, schedule, duration: float, **rollout_options):
    """Fly ``schedule`` for ``duration`` from x0 with the simulator (limits checked);
    ``rollout_options`` as ``simulate.rollout_aircraft`` (e.g. ``compile=True``: the fast kernel)."""
    from gkflight.dynamics import simulate as sim
    return sim.simulate(aircraft, x0, schedule, duration, **rollout_options)


def design_metrics(problem: CobraProblem, solution: ShootingSolution) -> dict:
    """Pitch, altitude, speed and final-state numbers of a solved design (OCP trajectory)."""
    X = problem.full_states(solution.states)
    layout = problem.aircraft.state_layout
    v = X[:, layout.v]
    pitch = flight_angle_deg("pitch", X[:, layout.q], is_symmetric(problem.spec))
    r_down = X[:, layout.index("r_down")]
    return {"max_pitch_deg": float(pitch.max()), "time_of_max_pitch_s": float(solution.times[np.argmax(pitch)]),
            "pitch_at_target_node_deg": float(pitch[problem.pitch_node_step]),
            "final_pitch_deg": float(pitch[-1]), "trim_pitch_deg": math.degrees(problem.trim_pitch),
            "final_pitch_rate_rad_s": float(X[-1, layout.index("omega_y")]),
            "final_flight_path_deg": flight_angle_deg("flight_path", v[-1]).item(),
            "final_speed_m_s": float(np.linalg.norm(v[-1])),
            "final_altitude_change_m": float(r_down[0] - r_down[-1]),
            "min_altitude_change_m": float((r_down[0] - r_down).min()),
            "max_abs_omega_rad_s": float(np.abs(X[:, layout.omega]).max()),
            "max_speed_m_s": float(np.linalg.norm(v, axis=1).max())}



def fixed_point_residual(aircraft: Aircraft, state, control) -> float:
    """max |step(x, c, c, c) - x - [h v, 0]| (state units; Newton's step of the simulator): 0 at a
    trim of ``ocp.trim``, the measure of the trimmed finish."""
    x, c = np.asarray(state, float).ravel(), np.asarray(control, float).ravel()
    layout = aircraft.state_layout
    x_next, _ = aircraft.step(x, c, c, c)
    x_next = np.array(x_next, float).ravel()
    shift = np.zeros_like(x)
    shift[layout.r] = aircraft.h * x[layout.v]
    return float(np.abs(x_next - x - shift).max())


def trim_finish_numbers(problem: CobraProblem, solution: ShootingSolution) -> dict:
    """The last node of a design as a trim: the step's fixed-point residual at the last node's
    controls held (:func:`fixed_point_residual`), the largest |wing rate| there, and the trim's
    speed, flight path, throttle, elevator and wing angles."""
    from gkflight.dynamics.aircraft import CONTROLS
    x, c = problem.full_states(solution.states[-1]).ravel(), solution.controls[-2]     # node K
    v = x[problem.aircraft.state_layout.v]
    angles = {f"{joint}_deg": math.degrees(c[CONTROLS.index(f"{joint}_left")]) for joint in ("sweep", "dihedral",
                                                                                          "incidence")}
    return {"fixed_point_residual": fixed_point_residual(problem.aircraft, x, c),
            "max_abs_final_wing_rate_rad_s": float(np.abs(c[CONTROLS.rates]).max()),
            "speed_m_s": float(np.linalg.norm(v)),
            "flight_path_deg": flight_angle_deg("flight_path", v).item(),
            "throttle": float(c[CONTROLS.throttle]), "elevator_deg": math.degrees(c[CONTROLS.elevator]), **angles}


def fly_with_hold(aircraft: Aircraft, schedule, spec, hold_s: float | None = None, h: float = 1e-3):
    """(flight, failure): ``schedule`` flown open loop at ``h`` on the aircraft of ``aircraft``'s
    case file from its own trim for the horizon and then ``hold_s`` (default ``spec.hold_s``)
    with the last controls held (the schedule holds its last node)."""
    from gkflight.dynamics import simulate as sim
    from gkflight.dynamics.aircraft import build_aircraft
    fine = aircraft if abs(aircraft.h - h) <= 1e-15 else build_aircraft(aircraft.config, aero=aircraft.aero, h=h)
    x0, _ = level_flight_start(fine, spec.speed_m_s, altitude=spec.altitude_m)
    duration = spec.horizon_s + (spec.hold_s if hold_s is None else hold_s)
    try:
        return resimulate(fine, x0, schedule, duration, compile=FAST_FLIGHTS), None
    except sim.SimulationError as error:
        return error.trajectory, str(error)


def hold_numbers(trajectory, horizon_s: float, level_pitch_deg: float, flight_path_deg: float = 0.0,
                 symmetric: bool = True) -> dict:
    """The hold after the horizon of a flight: the largest |pitch - level_pitch_deg| and
    |flight path - flight_path_deg| (deg) from ``horizon_s`` on, and the altitude change over it
    (:func:`flight_angle_deg`; ``symmetric``: the flight is symmetric)."""
    held = trajectory.t >= horizon_s - 1e-9
    pitch = flight_angle_deg("pitch", trajectory.q, symmetric)[held]
    v = trajectory.v_half[trajectory.t_half >= horizon_s - 1e-9]   # the intervals of the hold
    path = flight_angle_deg("flight_path", v)
    r_down = trajectory.r[held, DOWN]
    return {"hold_s": float(trajectory.t[-1] - horizon_s), "level_pitch_deg": float(level_pitch_deg),
            "max_pitch_deviation_deg": float(np.abs(pitch - level_pitch_deg).max()),
            "max_flight_path_deviation_deg": float(np.abs(path - flight_path_deg).max()),
            "altitude_change_m": float(r_down[0] - r_down[-1])}


# ----------------------------------------------------------------------------------------
# flights and their numbers
# ----------------------------------------------------------------------------------------
def tip_separation(trajectory, aircraft: Aircraft, tip):
    """p of the wingtip strip ``tip`` on the intervals [t_{k-1}, t_k] of a flight (the t_half
    grid): the GK state of a GK flight, p0(alpha) of a quasistatic one."""
    from gkflight.dynamics.aerofoil import p0
    index = trajectory.strip_names.index(tip)
    if trajectory.p.size:
        return trajectory.p[1:, index]
    return np.asarray(p0(trajectory.alpha[:, index], aircraft.strip_aerofoils[index]), float)


def flight_numbers(trajectory, aircraft: Aircraft, tip, symmetric: bool = True) -> dict:
    """Max pitch, altitude change, final speed, flight path (:func:`flight_angle_deg`;
    ``symmetric``: the flight is symmetric), the wingtip's time with p < SEPARATED_P (in all and
    after the pitch peak) of one flight, and its wing actuators' ``actuators``
    (``dynamics.actuator_energy``; None with ``actuators_unavailable`` when ``aircraft`` is not
    the flown one or its aerodynamics are beyond strip theory)."""
    pitch = flight_angle_deg("pitch", trajectory.q, symmetric)
    peak = int(np.argmax(pitch))
    separated = tip_separation(trajectory, aircraft, tip) < SEPARATED_P
    after = trajectory.t_half > trajectory.t[peak]
    v = trajectory.v_half[-1]
    return {"max_pitch_deg": float(pitch[peak]), "time_of_max_pitch_s": float(trajectory.t[peak]),
            "final_pitch_minus_trim_deg": float(pitch[-1] - pitch[0]),
            "altitude_change_m": float(trajectory.r[0, DOWN] - trajectory.r[-1, DOWN]),
            "min_altitude_change_m": float((trajectory.r[0, DOWN] - trajectory.r[:, DOWN]).min()),
            "final_speed_m_s": float(np.linalg.norm(v)),
            "final_flight_path_deg": flight_angle_deg("flight_path", v).item(),
            "tip_time_p_below_half_s": float(trajectory.h * separated.sum()),
            "tip_time_p_below_half_after_peak_s": float(trajectory.h * (separated & after).sum()),
            **actuator_numbers(trajectory, aircraft)}


def actuator_numbers(trajectory, aircraft: Aircraft) -> dict:
    """{"actuators": the wing joints' energy, peak power and torque of a flight of ``aircraft``
    (``ActuatorEnergy.as_dict``)}, or None with ``actuators_unavailable`` saying why."""
    from gkflight.dynamics.actuator_energy import flight_actuator_energy
    try:
        return {"actuators": flight_actuator_energy(aircraft.config, trajectory).as_dict()}
    except ValueError as error:
        return {"actuators": None, "actuators_unavailable": str(error)}


def fly_designs(config, schedules: dict, pairs, spec, duration: float, h: float = 1e-3, aircraft=None) -> tuple:
    """The design schedules flown at step ``h`` for every (design, model) of ``pairs`` (model
    "gk" or "quasistatic"), each from its own model's trim (as ``gkflight simulate --schedule``).
    (flights, failures): {(design, model): FlightTrajectory}, {(design, model): error message}
    for a flight a limit check or a Newton step stopped (its trajectory up to there kept)."""
    from gkflight.dynamics import simulate as sim
    from gkflight.dynamics.aircraft import build_aircraft
    flights, failures = {}, {}
    for model in sorted({m for _, m in pairs}):
        fine = (aircraft or {}).get(model) or build_aircraft(config, aero=model, h=h)
        x0, _ = level_flight_start(fine, spec.speed_m_s, altitude=spec.altitude_m)
        for design in [d for d, m in pairs if m == model]:
            schedule = schedules[design]
            try:
                flights[design, model] = resimulate(fine, x0, schedule, duration, compile=FAST_FLIGHTS)
            except sim.SimulationError as error:
                failures[design, model] = str(error)
                if error.trajectory is not None and error.trajectory.steps:
                    flights[design, model] = error.trajectory
    return flights, failures


def compare_designs(flights: dict, failures: dict, aircraft: Aircraft, tip, symmetric: bool = True) -> dict:
    """The comparison numbers of ``fly_designs``: per design and model ``flight_numbers``, and the
    seed's mechanism for the quasistatic design (GK minus quasistatic flight): the wingtip's time
    with p < 0.5 after the pitch peak and the final-altitude difference."""
    table = {}
    for (design, model), trajectory in flights.items():
        numbers = flight_numbers(trajectory, aircraft, tip, symmetric)
        numbers["failed"] = failures.get((design, model))
        table.setdefault(f"{design}_design", {})[model] = numbers
    out = {"tip_strip": tip, "separated_below_p": SEPARATED_P, "flights": table}
    qs = table.get("quasistatic_design", {})
    if "gk" in qs and "quasistatic" in qs:
        out["quasistatic_design_gk_minus_quasistatic"] = {
            "tip_time_p_below_half_after_peak_s": qs["gk"]["tip_time_p_below_half_after_peak_s"]
            - qs["quasistatic"]["tip_time_p_below_half_after_peak_s"],
            "final_altitude_difference_m": qs["gk"]["altitude_change_m"] - qs["quasistatic"]["altitude_change_m"],
            "max_pitch_difference_deg": qs["gk"]["max_pitch_deg"] - qs["quasistatic"]["max_pitch_deg"]}
    return out


# ----------------------------------------------------------------------------------------
# one design, and the comparison of two
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DesignEvaluation:
    """A design checked: ``metrics`` (:func:`design_metrics`), the OCP's own ``trajectory``, the
    ``schedule``; the replay at the OCP's step (``replay_error``: max |state difference|, NaN
    with ``replay_failure``); the 1 ms flight on ``aircraft_1ms`` (``trajectory_1ms``, up to a
    failure ``failure_1ms``; ``error_1ms``: max |pitch difference| (deg) at the OCP's nodes;
    ``summary_1ms``); the OCP trajectory's wingtip ``tip`` and its ``spectrum``."""

    metrics: dict
    trajectory: object = field(repr=False)
    schedule: object = field(repr=False)
    replay_error: float
    replay_failure: str | None
    trajectory_1ms: object = field(repr=False)
    failure_1ms: str | None
    error_1ms: float
    summary_1ms: dict
    tip: str
    spectrum: object = field(repr=False)
    aircraft_1ms: object = field(default=None, repr=False)


def _fly_1ms(problem: CobraProblem, schedule, flown_config, h: float = 1e-3) -> tuple:
    """(aircraft, trajectory or None, failure or None): the schedule flown at ``h`` on the aircraft
    of ``flown_config`` from its own trim (a limit or Newton failure keeps the flight up to it)."""
    from gkflight.dynamics import simulate as sim
    from gkflight.dynamics.aircraft import build_aircraft
    spec = problem.spec
    fine = build_aircraft(flown_config, aero=problem.aircraft.aero, h=h)   # the full aircraft (its own strips)
    x0_fine, _ = level_flight_start(fine, spec.speed_m_s, altitude=spec.altitude_m)
    try:
        return fine, resimulate(fine, x0_fine, schedule, spec.horizon_s, compile=FAST_FLIGHTS), None
    except sim.SimulationError as error:
        return fine, error.trajectory, str(error)
    except ValueError as error:
        return fine, None, str(error)


def _summary_1ms(trajectory, aircraft: Aircraft, failure, ocp_trajectory_, h: float, symmetric: bool) -> tuple:
    """(error_1ms, summary_1ms) of a 1 ms flight against the OCP's trajectory (pitch at its nodes)."""
    summary, error = {"failed": failure}, float("nan")
    if trajectory is None or not trajectory.steps:
        return error, summary
    pitch_fine = flight_angle_deg("pitch", trajectory.q, symmetric)
    stride = int(round(h / 1e-3))
    pitch_ocp = flight_angle_deg("pitch", ocp_trajectory_.q, symmetric)
    common = min(pitch_ocp.size, (pitch_fine.size - 1) // stride + 1)
    error = float(np.abs(pitch_fine[::stride][:common] - pitch_ocp[:common]).max())
    numbers = flight_numbers(trajectory, aircraft, wingtip_strip(trajectory.strip_names), symmetric)
    summary.update({"max_pitch_deg": numbers["max_pitch_deg"], "final_pitch_deg": float(pitch_fine[-1]),
                    "final_pitch_minus_trim_deg": numbers["final_pitch_minus_trim_deg"],
                    "final_flight_path_deg": numbers["final_flight_path_deg"],
                    "final_altitude_change_m": numbers["altitude_change_m"], "actuators": numbers["actuators"]})
    return error, summary


def evaluate_design(problem: CobraProblem, solution: ShootingSolution, flown_config=None,
                    fly_fine: bool = True) -> DesignEvaluation:
    """Evaluate a solved design: metrics, the OCP's trajectory and schedule, the replay at the
    OCP's step from its start, and (``fly_fine``) the 1 ms flight on the aircraft of
    ``flown_config`` (default the design's own) from its own trim."""
    from gkflight.dynamics import simulate as sim
    metrics = design_metrics(problem, solution)
    trajectory = ocp_trajectory(problem, solution)
    schedule = design_schedule(problem, solution)
    replay_failure, replay_error = None, float("nan")
    try:
        replay = resimulate(problem.aircraft, problem.x0, schedule, problem.spec.horizon_s)
        replay_error = float(np.abs(replay.states - problem.full_states(solution.states)).max())
    except (sim.SimulationError, ValueError) as error:   # a failed design may break a limit
        replay_failure = str(error)
    fine, trajectory_fine, failure_fine = None, None, None
    if fly_fine:
        fine, trajectory_fine, failure_fine = _fly_1ms(problem, schedule, flown_config or problem.aircraft.config)
    error_fine, summary_fine = _summary_1ms(trajectory_fine, fine, failure_fine, trajectory, problem.spec.h,
                                            is_symmetric(problem.spec))
    tip, spectrum = wingtip_spectrum(trajectory, problem.aircraft.semichords())
    return DesignEvaluation(metrics, trajectory, schedule, replay_error, replay_failure, trajectory_fine,
                            failure_fine, error_fine, summary_fine, tip, spectrum, fine)


def compare_gk_with_quasistatic(config, gk: DesignEvaluation, quasistatic_schedule, spec,
                                quasistatic_1ms=None, quasistatic_1ms_failure=None) -> tuple:
    """Both designs flown with both models at 1 ms on the aircraft of ``config`` (the seed's
    comparison, and beyond it), reusing the flights already made (the GK design flown GK, the
    quasistatic design flown quasistatic).  (flights, failures, flown aircraft, tip, comparison)."""
    from gkflight.dynamics.aircraft import build_aircraft
    schedules = {"quasistatic": quasistatic_schedule, "gk": gk.schedule}
    pairs = [("quasistatic", "gk"), ("gk", "quasistatic")]
    known = {("gk", "gk"): (gk.trajectory_1ms, gk.failure_1ms),
             ("quasistatic", "quasistatic"): (quasistatic_1ms, quasistatic_1ms_failure)}
    pairs += [key for key, (tr, _) in known.items() if tr is None]
    flights, failures = fly_designs(config, schedules, pairs, spec, spec.horizon_s, aircraft={"gk": gk.aircraft_1ms})
    for key, (tr, failed) in known.items():
        if tr is not None:
            flights[key] = tr
            if failed:
                failures[key] = failed
    flown = gk.aircraft_1ms if gk.aircraft_1ms is not None else build_aircraft(config, aero="gk", h=1e-3)
    tip = wingtip_strip(flown.strip_names)
    return flights, failures, flown, tip, compare_designs(flights, failures, flown, tip, is_symmetric(spec))
