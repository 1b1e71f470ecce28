"""A design flown closed loop at 1 ms: the time-varying LQR of its spec's ``[tracker]`` along the
design, then the hold at its final trim (docs/tracking.md, "The reference").

A design at the OCP's step h (10 ms) differs from its flight at 1 ms by the step's error.  Where
the manoeuvre is stable (the cobra) the open-loop flight stays near the design; where it is not
(the asymmetric heading reversal) the flight drifts away, and a tracker along that flight
follows the drift.  ``reference = "design"`` tracks the design's own states instead
(``design_reference.resampled_design``): the feedback then corrects the step's difference.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gkflight.dynamics import simulate as sim
from gkflight.dynamics.aircraft import Aircraft

from .design_reference import Reference, design_flight, resampled_design
from .tracking import TrackingGains, tracking_gains

__all__ = ["TrackedFlight", "design_tracking_reference", "fly_tracked"]


@dataclass(frozen=True)
class TrackedFlight:
    """The closed-loop flight (``trajectory``, up to a failure ``failure``), its ``gains`` and the
    ``controller`` that flew it."""

    gains: TrackingGains
    controller: object
    trajectory: object
    failure: str | None


def design_tracking_reference(aircraft: Aircraft, states, controls, h: float, M: int, kind: str,
                              source: str = "<design>") -> Reference:
    """The reference at ``aircraft``'s step of a design's full states (K+1, n_x) and node controls
    (K+3, 15) at step h, M steps an interval: ``kind`` "design", its states resampled
    (:func:`resampled_design`); "flight", this aircraft's flight of its controls from its trim
    (:func:`design_flight`, by the fast kernel)."""
    states, controls = np.asarray(states, float), np.asarray(controls, float)
    if kind == "design":
        return resampled_design(aircraft, states, controls, h, M, source)
    return design_flight(aircraft, states, controls, h, M, source, compile=True)


def fly_tracked(aircraft: Aircraft, reference: Reference, hold_s: float, weights, period_s: float,
                compile: bool = True) -> TrackedFlight:
    """Gains along ``reference`` (``tracking_gains`` with ``weights`` at controller period
    ``period_s``), flown from its first state for the reference and ``hold_s`` (``compile``: by the
    fast kernel)."""
    gains = tracking_gains(aircraft, reference, weights, period_s)
    controller = gains.controller(aircraft)
    duration = reference.steps * aircraft.h + hold_s
    try:
        trajectory = sim.simulate(aircraft, reference.states[0], None, duration, compile=compile, controller=controller,
                                  warn_alpha_range=False)
        return TrackedFlight(gains, controller, trajectory, None)
    except sim.SimulationError as error:
        return TrackedFlight(gains, controller, error.trajectory, str(error))
