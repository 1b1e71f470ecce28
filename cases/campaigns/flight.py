"""Monte Carlo flight cases: one dispersed open-loop flight of a control schedule per case.

:class:`FlightCase` holds everything that defines a flight (aircraft configuration, aero
model, step, duration, schedule, nominal start, dispersion draw, seed and index, success
criterion), so it is a self-contained task argument and its :attr:`FlightCase.key` (content
hash) addresses its result.  :func:`fly_case` is the function applied to each case on a
worker (or in-process): it takes the nominal aircraft from the worker-level cache (built, or
loaded from the compile cache, once per process and configuration, not per case), turns the
draw into the parametric step's parameter vector and interval winds (one kernel for every
case), applies the start perturbations, flies the schedule open loop (no tracker: the
designed controls as they are) and returns the case's metrics and a decimated trajectory.

Closed loop (:class:`TrackedFlightCase`): the case names its controller by ``controller_key``,
a content hash; the controller itself (gain tables, reference) travels to each worker once,
as a dask worker plugin (:func:`ship_controller`), not with every case.  ``loop="closed"``
flies it, ``loop="open"`` flies its reference controls without feedback (the design, then the
hold trim's controls); both then fly a hold segment of ``hold_s`` seconds, which succeeds when
pitch stays within ``hold_tol_deg`` of the hold trim's and the flight path within
``hold_tol_deg`` of level throughout.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from gkflight.dynamics.layouts import CONTROLS

from .dispersions import Draw, UnphysicalDraw, parameter_overrides
from .engine import content_hash

__all__ = ["PITCH_DEFINITION", "SuccessCriterion", "Start", "FlightCase", "TrackedFlightCase", "BUILD_COUNT",
           "worker_aircraft", "worker_build_count", "case_parameters", "case_wind", "start_state", "controller_key",
           "install_controller", "ship_controller", "fly_case", "unphysical_case", "nominal_start"]

#: the pitch is measured in the vertical plane of the start (north-down), so it passes 90 deg
PITCH_DEFINITION = "angle of the body x axis above the horizon in the north-down plane, atan2(-x_down, x_north)"


@dataclass(frozen=True)
class SuccessCriterion:
    """A recovered manoeuvre (defaults: the cobra designer's guarantee at 1 ms):
    maximum pitch >= ``min_max_pitch_deg``, |final pitch - trim pitch| <= ``final_pitch_tol_deg``,
    final flight-path angle >= ``min_final_flight_path_deg``; a failed step is a failure."""

    min_max_pitch_deg: float = 85.0
    final_pitch_tol_deg: float = 10.0
    min_final_flight_path_deg: float = -10.0

    def holds(self, max_pitch_deg, final_pitch_deg, trim_pitch_deg, final_flight_path_deg, failed) -> bool:
        return bool(not failed and max_pitch_deg >= self.min_max_pitch_deg
                    and abs(final_pitch_deg - trim_pitch_deg) <= self.final_pitch_tol_deg
                    and final_flight_path_deg >= self.min_final_flight_path_deg)


@dataclass(frozen=True)
class Start:
    """The nominal start: the trim state x0 and controls at ``speed_m_s`` (level flight)."""

    speed_m_s: float
    state: tuple
    control: tuple
    pitch_deg: float


@dataclass(frozen=True)
class FlightCase:
    """One Monte Carlo flight (see module docstring); ``key`` is its content hash."""

    aircraft: object            # AircraftConfig (case-file content + overrides), nominal
    aero: str
    h: float
    duration_s: float
    schedule: object            # ControlSchedule (absent surfaces filled with the trim's)
    start: Start
    draw: Draw
    seed: int
    index: int
    criterion: SuccessCriterion = SuccessCriterion()
    compile: bool = False
    record_every: int = 10      # decimation of the returned trajectory (steps)
    gust_shape: str = "1-cosine"

    @cached_property
    def key(self) -> str:
        return content_hash(self)


@dataclass(frozen=True)
class TrackedFlightCase(FlightCase):
    """A case of a closed-loop campaign (module docstring); ``schedule`` is unused (None)."""

    loop: str = "closed"          # "closed": the controller flies; "open": its reference controls
    controller_key: str = ""
    hold_s: float = 3.0
    hold_tol_deg: float = 5.0


# ----------------------------------------------------------------------------------------
# the campaign's controller: shipped once per worker
# ----------------------------------------------------------------------------------------
CONTROLLERS: dict = {}


def controller_key(controller) -> str:
    """Content hash of a FeedbackController (its law, tables and sensing)."""
    return content_hash({"law": controller.law.serialize(), "rows": controller.rows,
                         "reference": controller.reference, "memory": controller.memory,
                         "period_steps": controller.period_steps, "h": controller.h,
                         "state_names": controller.state_names, "sensing": controller.sensing})


def install_controller(controller) -> str:
    """Make ``controller`` available to :func:`fly_case` in this process; its key."""
    key = controller_key(controller)
    CONTROLLERS[key] = controller
    return key


def ship_controller(executor, controller) -> str:
    """Install ``controller`` here and, for a dask executor, on every worker (now and later ones)
    as a worker plugin: it travels once per worker.  Returns its key."""
    key = install_controller(controller)
    client = getattr(executor, "client", None)
    if client is not None:
        from distributed.diagnostics.plugin import WorkerPlugin

        class ControllerPlugin(WorkerPlugin):
            def __init__(self, controller):
                self.controller = controller

            def setup(self, worker):
                install_controller(self.controller)
        client.register_plugin(ControllerPlugin(controller), name=f"gkflight-controller-{key}")
    return key


def _controller(case: TrackedFlightCase):
    try:
        return CONTROLLERS[case.controller_key]
    except KeyError:
        raise RuntimeError(f"case {case.index}: controller {case.controller_key} was not shipped to this "
                           "process (campaigns.flight.ship_controller)") from None


# ----------------------------------------------------------------------------------------
# worker-level cache: one aircraft (and its compiled rollout) per process and configuration
# ----------------------------------------------------------------------------------------
_WORKER_CACHE: dict = {}
_CACHE_LIMIT = 4
BUILD_COUNT = {"aircraft": 0}


def _cached(key, build):
    value = _WORKER_CACHE.get(key)
    if value is None:
        while len(_WORKER_CACHE) >= _CACHE_LIMIT:  # a dispersed configuration per case must not pile up
            _WORKER_CACHE.pop(next(iter(_WORKER_CACHE)))
        value = _WORKER_CACHE[key] = build()
    return value


def worker_aircraft(config, aero: str, h: float):
    """The aircraft of ``config`` in this process (built once per configuration)."""
    from gkflight.dynamics.aircraft import build_aircraft

    def build():
        BUILD_COUNT["aircraft"] += 1
        return build_aircraft(config, aero=aero, h=h)
    return _cached(("aircraft", content_hash(config), aero, float(h).hex()), build)


def worker_build_count() -> int:
    """How many aircraft this process has built (for the tests of the worker cache)."""
    return BUILD_COUNT["aircraft"]


def _node_controls(case: FlightCase, n_steps: int):
    from gkflight.dynamics.schedule import node_controls

    return _cached(("controls", content_hash(case.schedule), n_steps, float(case.h).hex()),
                   lambda: node_controls(case.schedule, n_steps, case.h))


def case_parameters(aircraft, case: FlightCase):
    """The parameter vector of the case's draw (aircraft.parameter_layout)."""
    return aircraft.parameters(parameter_overrides(aircraft.parameter_layout, case.draw))


def case_wind(case: FlightCase, n_steps: int):
    """(n_steps + 1, 3) interval winds of the case's gust (zeros without one)."""
    from gkflight.dynamics.wind import Gust, interval_winds

    amplitude = case.draw.get("gust_amplitude_m_s")
    if not amplitude:
        return interval_winds(None, n_steps, case.h)
    onset = case.draw.get("gust_onset_s")
    if case.gust_shape == "sharp-edged":
        gust = Gust("sharp-edged", amplitude, onset)
    else:
        length = case.draw.get("gust_length_m")
        if not length > 0:
            raise ValueError(f"case {case.index}: drawn gust length {length:g} m is not positive")
        gust = Gust.from_length("1-cosine", amplitude, length, case.start.speed_m_s, onset)
    return interval_winds(gust, n_steps, case.h)


def start_state(aircraft, case: FlightCase, parameters=None) -> np.ndarray:
    """x0 of the case: the nominal trim state, perturbed by the draw's attitude and speed.

    Attitude: ZYX Euler angles of the trim plus (yaw, pitch, roll) deviations with the inertial
    velocity kept (so a pitch deviation is an alpha deviation); speed: the velocity scaled to
    V + dV along its direction.  GK states start at p0 of the perturbed first interval.
    """
    from gkflight.dynamics import quaternion as quat

    x0 = np.array(case.start.state, float)
    d_pitch, d_roll, d_yaw = (math.radians(case.draw.get(n)) for n in ("pitch_deg", "roll_deg", "yaw_deg"))
    d_speed = case.draw.get("speed_m_s")
    if not (d_pitch or d_roll or d_yaw or d_speed):
        return x0      # the nominal trim state (GK states of the nominal sections)
    layout = aircraft.state_layout
    yaw, pitch, roll = (float(np.ravel(a)[0]) for a in quat.to_euler(x0[layout.q] / np.linalg.norm(x0[layout.q])))
    attitude = np.asarray(quat.from_euler(yaw + d_yaw, pitch + d_pitch, roll + d_roll), float).ravel()
    speed = case.start.speed_m_s
    if speed + d_speed <= 0:
        raise ValueError(f"case {case.index}: initial speed {speed + d_speed:g} m/s is not positive")
    direction = x0[layout.v] / np.linalg.norm(x0[layout.v])
    control = np.array(case.start.control, float)
    return aircraft.initial_state(position=x0[layout.r], attitude=attitude, velocity=(speed + d_speed) * direction,
                                  control=control, parameters=parameters)


def _pitch_deg(q) -> np.ndarray:
    """Pitch (deg) of ``PITCH_DEFINITION`` of quaternions q (n, 4)."""
    from gkflight.dynamics import quaternion as quat

    return np.degrees(quat.vertical_plane_pitch(q))


def _wingtip_k(trajectory, aircraft) -> float:
    """Largest conservative k containing 99% of the alpha spectrum of the two wingtip strips."""
    from gkflight.dynamics.aircraft import WINGS
    from gkflight.dynamics.validity import wingtip_spectrum

    ks = []
    for side, _ in WINGS:
        if trajectory.steps < 4 or not any(n.startswith(side) for n in trajectory.strip_names):
            continue
        _, spectrum = wingtip_spectrum(trajectory, aircraft.semichords(), side)
        ks.append(spectrum.k_containing(0.99, conservative=True))
    return max(ks) if ks else float("nan")


def fly_case(case: FlightCase) -> dict:
    """Fly one case; its metrics and decimated trajectory (numbers and arrays only).

    A failed step (SimulationError) is a result, not an error: ``failed`` = True, ``failure``
    the message, metrics of the flight up to that step.
    """
    from gkflight.dynamics import simulate as sim
    from gkflight.dynamics.quaternion import DOWN, EAST, NORTH

    n_steps = int(round(case.duration_s / case.h))
    aircraft = worker_aircraft(case.aircraft, case.aero, case.h)   # the nominal aircraft: one kernel
    try:
        parameters = case_parameters(aircraft, case)              # the draw as the step's inputs
    except UnphysicalDraw as error:                               # a failed case, not an abort
        return unphysical_case(case, aircraft, f"case {case.index}: {error}")
    x0 = start_state(aircraft, case, parameters)
    failure = ""
    tracked = isinstance(case, TrackedFlightCase)
    controller = _controller(case) if tracked else None
    if not tracked:
        loop = {"controls": _node_controls(case, n_steps)}
    elif case.loop == "closed":
        loop = {"controls": None, "controller": controller.with_sensing(replace(
            controller.sensing, seed=(*np.atleast_1d(controller.sensing.seed), case.seed, case.index + 1)))}
    else:
        loop = {"controls": controller.node_controls(n_steps)}
    try:
        wind = case_wind(case, n_steps)
        trajectory = sim.rollout_aircraft(aircraft, x0, n_steps=n_steps, compile=case.compile, parameters=parameters,
                                          wind=wind, **loop)
    except sim.SimulationError as error:
        trajectory, failure = error.trajectory, str(error)
    layout = aircraft.state_layout
    tr = trajectory
    pitch = _pitch_deg(tr.q)
    v_end = tr.v_half[-1] if tr.steps else tr.v[-1]
    final_path = math.degrees(math.atan2(-v_end[DOWN], math.hypot(v_end[NORTH], v_end[EAST])))
    altitude = -tr.r[:, DOWN]
    stride = max(1, int(case.record_every))
    rows = np.arange(0, tr.t.size, stride)
    failed = bool(failure)
    success = case.criterion.holds(float(pitch.max()), float(pitch[-1]), case.start.pitch_deg, final_path, failed)
    extra = {}
    if tracked:
        extra = _tracked_metrics(case, tr, controller, rows, wind)
        # level: the flight path, and the attitude to the air (in a gust the pitch must follow it)
        success = success and tr.steps == n_steps and extra["hold_max_air_attitude_deviation_deg"] <= case.hold_tol_deg \
            and extra["hold_max_abs_flight_path_deg"] <= case.hold_tol_deg
    return extra | {
        "index": case.index, "key": case.key, "seed": case.seed,
        "failed": failed, "failure": failure, "steps": tr.steps,
        "max_pitch_deg": float(pitch.max()), "final_pitch_deg": float(pitch[-1]),
        "trim_pitch_deg": case.start.pitch_deg,
        "final_flight_path_deg": final_path,
        "altitude_change_m": float(altitude[-1] - altitude[0]),
        "min_altitude_change_m": float((altitude - altitude[0]).min()),
        "final_speed_m_s": float(np.linalg.norm(v_end)),
        "max_wingtip_k": _wingtip_k(tr, aircraft),
        "success": success,
        "t": tr.t[rows], "north_m": tr.r[rows, NORTH], "altitude_m": altitude[rows], "pitch_deg": pitch[rows],
        "speed_m_s": np.linalg.norm(tr.states[rows][:, layout.v], axis=1),
        "states": tr.states[rows],
    }


def unphysical_case(case: FlightCase, aircraft, failure: str) -> dict:
    """The result of a case that cannot be flown (its draw is unphysical): failed, with its
    reason, every metric NaN and one NaN sample as its trajectory (``fly_case``'s fields)."""
    nan = float("nan")
    metrics = ("max_pitch_deg", "final_pitch_deg", "final_flight_path_deg", "altitude_change_m",
               "min_altitude_change_m", "final_speed_m_s", "max_wingtip_k")
    sample = np.full(1, nan)
    extra = {}
    if isinstance(case, TrackedFlightCase):   # the tracked fields too, so a campaign's figures take it
        n_controls = CONTROLS.size
        extra = {"loop": case.loop, "max_pitch_error_deg": nan, "hold_pitch_deg": nan,
                 "hold_max_pitch_deviation_deg": nan, "hold_max_abs_flight_path_deg": nan,
                 "hold_max_air_attitude_deviation_deg": nan,
                 "t_error": np.zeros(1), "pitch_error_deg": sample, "controls": np.full((1, n_controls), nan),
                 "saturated_s": np.full(n_controls, nan), "max_saturated_s": nan}
    return extra | {"index": case.index, "key": case.key, "seed": case.seed, "failed": True, "failure": failure, "steps": 0,
            **{name: nan for name in metrics}, "trim_pitch_deg": case.start.pitch_deg, "success": False,
            "t": np.zeros(1), "north_m": sample, "altitude_m": sample, "pitch_deg": sample, "speed_m_s": sample,
            "states": np.full((1, aircraft.state_layout.size), nan)}


def _tracked_metrics(case: TrackedFlightCase, trajectory, controller, rows, wind) -> dict:
    """Hold, tracking-error and saturation metrics of a closed-loop campaign's case."""
    from gkflight.cases.studies.tracking_plots import tracking_metrics

    hold_start = case.duration_s - case.hold_s
    metrics = tracking_metrics(trajectory, controller, hold_start, wind)
    every = max(1, int(case.record_every) // controller.period_steps)
    steps = metrics.pop("error_steps")[::every]
    error = metrics.pop("pitch_error_deg")[::every]
    return metrics | {"loop": case.loop, "t_error": steps * case.h, "pitch_error_deg": error,
                      "controls": trajectory.controls[rows], "saturated_s": np.array(metrics["saturated_s"]),
                      "max_saturated_s": float(max(metrics["saturated_s"]))}


def nominal_start(aircraft, speed: float, schedule, schedule_name: str = "schedule") -> Start:
    """Trimmed level flight at ``speed`` with the schedule's wing angles at t = 0 (the start
    ``gkflight simulate`` uses); ValueError if there is none within the limits."""
    from pathlib import Path

    from gkflight.cases.studies.simulate import trimmed_start

    x0, trim, _ = trimmed_start(aircraft, speed, schedule.sample([0.0])[0], Path(schedule_name), False)
    pitch = float(_pitch_deg(np.asarray(x0)[aircraft.state_layout.q][None, :])[0])
    return Start(float(speed), tuple(float(v) for v in x0), tuple(float(v) for v in trim), pitch)
