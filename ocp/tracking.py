"""Time-varying LQR along a manoeuvre: the exact linearisation of the step along the reference
flight, the backward Riccati recursion to the final trim, and the gains as a saved result
(docs/tracking.md).

Coordinates.  The error at controller node t_j = j T (T = m h, ``period_steps`` m) is

    z_j = [xi_j, c[k]:<channel> (9), c[k-1]:<channel> (9), c[k-2]:<angle> (6)]

xi_j the chart of ``ocp.stability`` (``to_chart``: rotation in the tangent chart of the
reference attitude, airspeed/alpha/beta, body rates, the aerodynamic states: p, lagged angles,
circulations) of x(t_j) about the
reference x_ref(t_j), with the altitude r_down kept and r_north, r_east dropped (the step is
invariant to horizontal translation: they never feed back); the memory holds the deviations
du of the applied input channels (throttle, elevator, rudder, six wing angles) from the
reference's at t_j, t_{j-1} and the wing angles at t_{j-2}, exactly as ``stability.linearise``
(which this equals at a trim with m = 1).  Between controller nodes the channel deviation is
linear in time (first-order hold) and the wing-angle rate deviation its slope,

    du(t) = (1 - theta) du_j + theta du_{j+1},   drate = (ds_{j+1} - ds_j) / T,
    theta = (t - t_j) / T  on  (t_j, t_{j+1}],

so at m = 1 the node rate is the backward node difference of ``linearise``.  One period maps
z_j -> z_{j+1} through m steps (:func:`period_map`); A_j, B_j are its exact Jacobians at z = 0:
the step's by the implicit function theorem on its residual form (exact AD of
``aircraft.defect``, one Function mapped over every step), chained with the chart's.

Gains: ``riccati.riccati_recursion`` backward from the infinite-horizon cost of the final
trim (``riccati.infinite_horizon`` there: the hold gain), weights by Bryson's rule
(``riccati.TrackingWeights``) with the wing-angle rates penalised through the cross term.  The
unsteady lifting line's circulations are not fed back: their gains are folded into the other
coordinates' through the circulations at rest of the measured flow (:func:`fold_circulations`).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from gkflight.dynamics.aircraft import CONTROLS, Aircraft, build_aircraft
from gkflight.dynamics.cache import per_aircraft
from gkflight.ocp.design_reference import (DesignError, Reference, design_strips, final_trim, load_design,
                                           reference_from_schedule)
from gkflight.ocp.hold_trim import hold_trim
from gkflight.ocp.riccati import TrackingWeights, infinite_horizon, riccati_recursion
from gkflight.ocp.state_reduction import saved_layout
from gkflight.ocp.stability import ANGLE_CHANNELS, INPUT_NAMES, channel_maps, chart_names, from_chart, to_chart
from gkflight.ocp.trim import OperatingPoint

__all__ = ["UNTRACKED", "CIRCULATION_FEEDBACK", "Reference", "TrackingGains", "DesignError", "control_limits",
           "tracked_names", "memory_names", "chart_selection", "period_steps", "node_weights", "period_map",
           "step_jacobians", "chart_jacobians", "linearise_along", "linearise_trim", "weight_matrices",
           "circulation_estimates", "fold_circulations", "reference_from_schedule", "load_design", "design_reference",
           "strip_theory_design_reference", "final_trim", "tracking_gains", "is_gains_file", "gains_from_file"]

UNTRACKED = ("r_north", "r_east")       # chart coordinates that never feed back (translation)
CIRCULATION_FEEDBACK = ("at_rest", "measured")   # the unsteady lifting line's circulations in the law
GAINS_FORMAT = "gkflight-tracking-gains-1"


# ----------------------------------------------------------------------------------------
# names, channels, limits
# ----------------------------------------------------------------------------------------
def tracked_names(aircraft: Aircraft) -> tuple:
    """Names of xi: the chart coordinates less UNTRACKED."""
    return tuple(n for n in chart_names(aircraft) if n not in UNTRACKED)


def memory_names() -> tuple:
    return (tuple(f"c[k]:{c}" for c in INPUT_NAMES) + tuple(f"c[k-1]:{c}" for c in INPUT_NAMES)
            + tuple(f"c[k-2]:{c}" for c in ANGLE_CHANNELS))


def control_limits(aircraft: Aircraft) -> tuple:
    """(lower, upper) (15,) of every control entry from the case file: throttle [0, 1], flap
    limits of elevator and rudder, joint angle and rate limits (rad, rad/s)."""
    config = aircraft.config
    limits = config.wing.limits
    lower, upper = np.zeros(CONTROLS.size), np.zeros(CONTROLS.size)
    lower[CONTROLS.throttle], upper[CONTROLS.throttle] = 0.0, 1.0
    for index, surface in ((CONTROLS.elevator, config.horizontal_tail), (CONTROLS.rudder, config.vertical_tail)):
        lower[index], upper[index] = -math.radians(surface.flap_limit_deg), math.radians(surface.flap_limit_deg)
    for name in ANGLE_CHANNELS:
        joint = name.rsplit("_", 1)[0]
        low, high = limits.angle_limits_deg(joint)
        lower[CONTROLS.index(name)], upper[CONTROLS.index(name)] = math.radians(low), math.radians(high)
        rate = math.radians(limits.rate_limit_deg_s(joint))
        lower[CONTROLS.index(f"{name}_rate")], upper[CONTROLS.index(f"{name}_rate")] = -rate, rate
    return lower, upper


def period_steps(aircraft: Aircraft, period_s: float | None) -> int:
    """m = period_s / h (None: 1); ValueError unless period_s is a whole multiple of the step."""
    if period_s is None:
        return 1
    period_s = float(period_s)
    ratio = period_s / aircraft.h
    m = int(round(ratio))
    if not (math.isfinite(period_s) and m >= 1 and abs(ratio - m) <= 1e-9 * max(1.0, ratio)):
        raise ValueError(f"period_s = {period_s:g} s is not a whole multiple of the aircraft's step "
                         f"h = {aircraft.h:g} s")
    return m


def node_weights(m: int) -> tuple:
    """(values (m+2, 3), rates (m+2, 4)): the channel deviation at the stencil nodes t_j - h ..
    t_{j+1} of period j as weights of (du_{j+1}, du_j, du_{j-1}), and the angle-rate deviation
    times T as weights of (ds_{j+1}, ds_j, ds_{j-1}, ds_{j-2}) (module docstring)."""
    values, rates = np.zeros((m + 2, 3)), np.zeros((m + 2, 4))
    if m == 1:      # node t_j - h = t_{j-1} ends period j - 2
        values[0], rates[0] = (0, 0, 1), (0, 0, 1, -1)
    else:           # node t_j - h inside period j - 1
        values[0], rates[0] = (0, (m - 1) / m, 1 / m), (0, 1, -1, 0)
    values[1], rates[1] = (0, 1, 0), (0, 1, -1, 0)
    for o in range(1, m + 1):
        values[o + 1], rates[o + 1] = (o / m, 1 - o / m, 0), (1, -1, 0, 0)
    return values, rates


# ----------------------------------------------------------------------------------------
# the period map and its exact Jacobians
# ----------------------------------------------------------------------------------------
def chart_selection(aircraft: Aircraft) -> np.ndarray:
    """E (n_chart x n_xi): the chart from xi (UNTRACKED entries 0); xi = E' chart."""
    names, kept = chart_names(aircraft), tracked_names(aircraft)
    E = np.zeros((len(names), len(kept)))
    for j, name in enumerate(kept):
        E[names.index(name), j] = 1.0
    return E


def period_map(aircraft: Aircraft, m: int) -> ca.Function:
    """Function (xi, memory, du, x_ref, x_ref_next, controls) -> (xi_next, memory_next): one
    controller period of m steps in the error coordinates, nonlinear (the definition that
    :func:`linearise_along` differentiates; finite differences of it check the Jacobians); ``controls`` (15 x (m+2)) the
    reference node controls at t_j - h .. t_{j+1}, ``du`` the channel deviation at t_{j+1}."""
    layout = aircraft.state_layout
    n_gk = layout.n_gk        # every aerodynamic state: p, lagged angles, circulations
    E = ca.DM(chart_selection(aircraft))
    S, R, G = (ca.DM(a) for a in channel_maps())
    n_in, n_ang = len(INPUT_NAMES), len(ANGLE_CHANNELS)
    xi = ca.MX.sym("xi", E.shape[1])
    memory = ca.MX.sym("memory", 2 * n_in + n_ang)
    du = ca.MX.sym("du", n_in)
    x_ref, x_ref_next = ca.MX.sym("x_ref", layout.size), ca.MX.sym("x_ref_next", layout.size)
    window = ca.MX.sym("controls", CONTROLS.size, m + 2)
    u_cur, u_prev, s_pp = ca.vertsplit(memory, [0, n_in, 2 * n_in, 2 * n_in + n_ang])
    value_w, rate_w = node_weights(m)
    period = m * aircraft.h
    angles = [G @ du, G @ u_cur, G @ u_prev, s_pp]
    nodes = []
    for o in range(m + 2):   # building only
        dv = float(value_w[o, 0]) * du + float(value_w[o, 1]) * u_cur + float(value_w[o, 2]) * u_prev
        dr = sum(float(rate_w[o, i]) * angles[i] for i in range(4)) / period
        nodes.append(window[:, o] + S @ dv + R @ dr)
    x = from_chart(E @ xi, x_ref, n_gk)
    for k in range(m):       # building only
        x, _ = aircraft.step(x, nodes[k], nodes[k + 1], nodes[k + 2])
    xi_next = E.T @ to_chart(x, x_ref_next, n_gk)
    return ca.Function("tracking_period_map", [xi, memory, du, x_ref, x_ref_next, window],
                       [xi_next, ca.vertcat(du, u_cur, G @ u_prev)],
                       ["xi", "memory", "du", "x_ref", "x_ref_next", "controls"], ["xi_next", "memory_next"])


@per_aircraft
def step_jacobians(aircraft: Aircraft) -> ca.Function:
    """Function (x, x_next, c_prev, c, c_next) -> (D_x, D_next, D_prev, D_c, D_cnext): exact AD
    Jacobians of the residual form ``aircraft.defect`` (SX), zero exactly on the step; by the
    implicit function theorem dx_next/d(.) = -D_next^-1 D_(.), the derivative of the step's
    Newton solve (``stability.linearise`` differentiates the rootfinder: the same to round-off).
    The residual's common subexpressions are merged before differentiation (``ca.cse``: the
    lifting line's influence is built twice in the step), the same derivatives to round-off in
    fewer instructions; built once per aircraft object (``dynamics.cache.per_aircraft``)."""
    f = aircraft.defect
    args = [ca.SX.sym(f.name_in(i), f.size_in(i)) for i in range(f.n_in())]
    defect = ca.cse(f(*args))
    # one Jacobian in every input, split by columns: one pass over the graph instead of five
    columns = np.cumsum([0] + [a.numel() for a in args]).tolist()
    return ca.Function("defect_jacobians", args, ca.horzsplit(ca.jacobian(defect, ca.vertcat(*args)), columns),
                       [f.name_in(i) for i in range(f.n_in())], ["D_x", "D_next", "D_prev", "D_c", "D_cnext"])


@per_aircraft
def chart_jacobians(aircraft: Aircraft) -> ca.Function:
    """Function (x_ref) -> (into, out_of): d from_chart(E xi, x_ref)/d xi at xi = 0 (n_x x n_xi)
    and d E' to_chart(x, x_ref)/dx at x = x_ref (n_xi x n_x); built once per aircraft object."""
    layout = aircraft.state_layout
    E = ca.DM(chart_selection(aircraft))
    xi, x, x_ref = ca.SX.sym("xi", E.shape[1]), ca.SX.sym("x", layout.size), ca.SX.sym("x_ref", layout.size)
    into = ca.substitute(ca.jacobian(from_chart(E @ xi, x_ref, layout.n_gk), xi), xi, ca.DM.zeros(xi.shape))
    out_of = ca.substitute(ca.jacobian(E.T @ to_chart(x, x_ref, layout.n_gk), x), x, x_ref)
    return ca.Function("chart_jacobians", [x_ref], [into, out_of], ["x_ref"], ["into", "out_of"])


def _node_maps(m: int, h: float) -> tuple:
    """(L (m+2, 15, 33), M (24, 33)): the control deviation at the stencil nodes of a period and
    the next memory, as matrices over (memory (u_j, u_{j-1}, s_{j-2}), du_{j+1})."""
    S, R, G = channel_maps()
    n_in, n_ang = S.shape[1], G.shape[0]
    zero = np.zeros((n_in, n_in))
    pick = {"next": np.hstack([zero, zero, np.zeros((n_in, n_ang)), np.eye(n_in)]),
            "cur": np.hstack([np.eye(n_in), zero, np.zeros((n_in, n_ang + n_in))]),
            "prev": np.hstack([zero, np.eye(n_in), np.zeros((n_in, n_ang + n_in))])}
    s_pp = np.hstack([np.zeros((n_ang, 2 * n_in)), np.eye(n_ang), np.zeros((n_ang, n_in))])
    angles = [G @ pick["next"], G @ pick["cur"], G @ pick["prev"], s_pp]
    value_w, rate_w = node_weights(m)
    L = np.array([S @ sum(value_w[o, i] * pick[k] for i, k in enumerate(("next", "cur", "prev")))
                  + R @ sum(rate_w[o, i] * angles[i] for i in range(4)) / (m * h) for o in range(m + 2)])
    M = np.vstack([pick["next"], pick["cur"], G @ pick["prev"]])
    return L, M


def _stacked(value, count) -> np.ndarray:
    """(count, rows, cols) from a mapped Function's (rows, count cols) output."""
    value = np.array(value)
    return value.reshape(value.shape[0], count, -1).transpose(1, 0, 2)


def linearise_along(aircraft: Aircraft, states, controls, m: int, jacobians: tuple | None = None) -> tuple:
    """(A (J, n_z, n_z), B (J, n_z, 9)) of the J = K / m periods of the reference flight
    ``states`` (K+1, n_x) at the aircraft's step with node controls (K+3, 15) (nodes -1..K+1):
    the exact step Jacobians from one Function mapped over the periods (:func:`step_jacobians`),
    evaluated at the i-th step of every period and chained through the m steps.  ``jacobians``: the
    Functions (step_jacobians, chart_jacobians) of this aircraft to reuse (built when None)."""
    states, controls = np.asarray(states, float), np.asarray(controls, float)
    K = states.shape[0] - 1
    if K % m or K < m:
        raise ValueError(f"the reference has {K} steps, not a whole number (>= 1) of controller periods "
                         f"of {m} steps")
    if controls.shape != (K + 3, CONTROLS.size):
        raise ValueError(f"reference controls must be ({K + 3}, {CONTROLS.size}), got {controls.shape}")
    J = K // m
    step_jac, chart_jac = (step_jacobians(aircraft), chart_jacobians(aircraft)) if jacobians is None else jacobians
    into, out_of = (_stacked(v, J + 1) for v in chart_jac.map(J + 1)(states[::m].T))
    L, M = _node_maps(m, aircraft.h)
    n_xi = into.shape[2]
    sensitivity = np.concatenate([into[:-1], np.zeros((J, states.shape[1], L.shape[2]))], axis=2)
    each_period = step_jac.map(J)
    for i in range(m):       # the i-th step of every period at once (memory O(J), not O(K))
        k = m * np.arange(J) + i
        D_x, D_next, D_prev, D_c, D_cnext = (_stacked(v, J) for v in each_period(
            states[k].T, states[k + 1].T, controls[k].T, controls[k + 1].T, controls[k + 2].T))
        rhs = D_x @ sensitivity
        rhs[:, :, n_xi:] += D_prev @ L[i] + D_c @ L[i + 1] + D_cnext @ L[i + 2]
        sensitivity = -np.linalg.solve(D_next, rhs)
    xi_rows = out_of[1:] @ sensitivity
    memory_block = np.hstack([np.zeros((M.shape[0], n_xi)), M])           # memory_next = (du, u_j, s_{j-1})
    memory_rows = np.broadcast_to(memory_block, (J,) + memory_block.shape)
    jac = np.concatenate([xi_rows, memory_rows], axis=1)
    n_z = jac.shape[1]
    return jac[:, :, :n_z], jac[:, :, n_z:]


def circulation_estimates(aircraft: Aircraft, A) -> np.ndarray:
    """S (..., n_gamma, n_z) of the period maps' Jacobians A (..., n_z, n_z): the circulations that the
    linearised period leaves in place with the other error coordinates z_o given,

        Gamma = A_gg Gamma + A_go z_o   ->   dGamma = S_j z = (I - A_gg)^-1 A_go z_o

    (S_j 0 on the circulations' own coordinates): their quasi-steady estimate from the measured
    flow, which replaces the unmeasurable circulations in the law.  At m = 1 this is the exact
    derivative of the circulations at rest of the interval (``aircraft.p0_of_interval``: the
    relaxation's fixed point is the steady lifting line's solve), at the state's p."""
    A = np.asarray(A, float)
    index = _circulation_coordinates(aircraft)
    others = [i for i in range(A.shape[-1]) if i not in index]
    rows = A[..., index, :]
    S = np.zeros(rows.shape)
    S[..., others] = np.linalg.solve(np.eye(len(index)) - rows[..., index], rows[..., others])
    return S


def _circulation_coordinates(aircraft: Aircraft) -> list:
    return [i for i, name in enumerate(tracked_names(aircraft)) if name.startswith("gamma:")]


def fold_circulations(aircraft: Aircraft, gains, S) -> np.ndarray:
    """The gains (..., 9, n_z) with the circulations' columns folded into the others through their
    quasi-steady estimates S (:func:`circulation_estimates`): K_j T_j, T_j the identity with the
    circulation rows replaced by S_j, so the law's circulation columns are 0 (not fed back)."""
    index = _circulation_coordinates(aircraft)
    T = np.broadcast_to(np.eye(np.shape(gains)[-1]), np.shape(S)[:-2] + (np.shape(gains)[-1],) * 2).copy()
    T[..., index, :] = S
    return np.asarray(gains) @ T


def _trim_reference(aircraft: Aircraft, op: OperatingPoint, m: int) -> tuple:
    """(states (m+1, n_x), controls (m+3, 15)) of steady flight at ``op`` over one period."""
    states = np.tile(op.state, (m + 1, 1))
    layout = aircraft.state_layout
    states[:, layout.r] += aircraft.h * np.arange(m + 1)[:, None] * op.state[layout.v]
    return states, np.tile(op.control, (m + 3, 1))


def linearise_trim(aircraft: Aircraft, op: OperatingPoint, m: int = 1, jacobians: tuple | None = None) -> tuple:
    """(A, B) of one controller period at the trim ``op`` (time invariant; ``jacobians`` as
    :func:`linearise_along`)."""
    A, B = linearise_along(aircraft, *_trim_reference(aircraft, op, m), m, jacobians)
    return A[0], B[0]


# ----------------------------------------------------------------------------------------
# weights (Bryson's rule)
# ----------------------------------------------------------------------------------------
def _tolerance(name: str, weights: TrackingWeights) -> float | None:
    deg = math.pi / 180
    table = {"r_down": weights.altitude_m, "airspeed": weights.airspeed_m_s, "alpha": weights.alpha_deg * deg,
             "beta": weights.beta_deg * deg}
    if name in table:
        return table[name]
    if name.startswith("rot_"):
        return weights.attitude_deg * deg
    if name.endswith("_rate"):
        return weights.body_rate_deg_s * deg
    if name.startswith("p:"):
        return weights.separation
    return None


def _ranges(aircraft: Aircraft, weights: TrackingWeights, m: int, controls, n_periods) -> tuple:
    """(half (J, 9), rate (J, 6)): the Bryson ranges of the channels and wing-angle rates per
    period: half the limit range, or with reference ``controls`` the headroom min(c - low,
    high - c) of the reference at the period's nodes, floored at ``headroom_floor`` x the full one."""
    lower, upper = control_limits(aircraft)
    index = [CONTROLS.index(n) for n in INPUT_NAMES]
    rate_index = [CONTROLS.index(f"{n}_rate") for n in ANGLE_CHANNELS]
    half = 0.5 * (upper - lower)
    if controls is None:
        return half[index][None, :], upper[rate_index][None, :]
    rows = m * np.arange(n_periods)[:, None] + np.arange(2, m + 2)[None, :]     # nodes jm+1 .. jm+m
    c = np.asarray(controls, float)[rows]
    room = np.minimum(c - lower, upper - c).min(axis=1)
    room = np.maximum(room, weights.headroom_floor * half)
    return room[:, index], room[:, rate_index]


def weight_matrices(aircraft: Aircraft, weights: TrackingWeights, m: int, controls=None,
                    n_periods: int | None = None) -> tuple:
    """(Q, R, N), each (J, ...) per controller period (J = 1 without ``controls``): Q = diag(1/tol^2)
    on xi (0 on the memory), R = diag(1/(control_fraction x range)^2) on the channels and the
    wing-angle rate (ds_{j+1} - ds_j)/T weighted 1/(rate_fraction x rate range)^2 (into R, Q's
    c[k] block and the cross term N); ranges from :func:`_ranges` (the reference's headroom)."""
    names = tracked_names(aircraft) + memory_names()
    half, rate = _ranges(aircraft, weights, m, controls, n_periods)
    J, n_z, n_in = half.shape[0], len(names), len(INPUT_NAMES)
    q = np.zeros(n_z)
    for i, name in enumerate(names):
        tol = _tolerance(name, weights)
        q[i] = 0.0 if tol is None else 1.0 / tol ** 2
    Q = np.tile(np.diag(q), (J, 1, 1))
    R = np.zeros((J, n_in, n_in))
    N = np.zeros((J, n_z, n_in))
    R[:, np.arange(n_in), np.arange(n_in)] = 1.0 / (weights.control_fraction * half) ** 2
    period = m * aircraft.h
    for a, name in enumerate(ANGLE_CHANNELS):
        w = 1.0 / (weights.rate_fraction * rate[:, a] * period) ** 2
        i, j = names.index(f"c[k]:{name}"), INPUT_NAMES.index(name)
        R[:, j, j] += w
        Q[:, i, i] += w
        N[:, i, j] -= w
    return Q, R, N



# ----------------------------------------------------------------------------------------
# the gains
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrackingGains:
    """Time-varying LQR gains along a reference and the hold at its final trim.

    Law at controller node j (u = -K z, ``control.dlqr``'s sign): du_{j+1} = -gains[j] z_j for
    j < n_periods, then -hold_gain z_j about the trim (``hold_state``, ``hold_control``).
    ``reference_states`` (K+1, n_x) and ``reference_controls`` (K+3, 15) at step h; the
    controller period is ``period_steps`` steps; ``coordinates`` name z, ``inputs`` du.
    """

    h: float
    period_steps: int
    aero: str
    strips: tuple
    state_names: tuple
    coordinates: tuple
    inputs: tuple
    gains: np.ndarray
    hold_gain: np.ndarray
    hold_cost: np.ndarray
    hold_state: np.ndarray
    hold_control: np.ndarray
    reference_states: np.ndarray
    reference_controls: np.ndarray
    weights: TrackingWeights = field(default_factory=TrackingWeights)
    source: str = "<reference>"
    #: the unsteady lifting line's circulations: "at_rest" (folded into the other gains) or
    #: "measured" (fed back), as :func:`tracking_gains` computed them
    circulations: str = "at_rest"

    @property
    def period_s(self) -> float:
        return self.period_steps * self.h

    @property
    def n_periods(self) -> int:
        return self.gains.shape[0]

    def check_aircraft(self, aircraft: Aircraft) -> None:
        """ValueError naming the mismatch unless ``aircraft`` is the one the gains were computed for."""
        mismatches = [f"{name} {mine!r} (this aircraft: {theirs!r})" for name, mine, theirs in (
            ("aero", self.aero, aircraft.aero), ("strips", self.strips, design_strips(aircraft.config)),
            ("h", self.h, aircraft.h), ("state_names", self.state_names, aircraft.state_layout.names))
            if mine != theirs]
        if mismatches:
            raise ValueError(f"{self.source}: gains computed for another aircraft: " + "; ".join(mismatches))

    def controller(self, aircraft: Aircraft, sensing=None):
        """This tracker as a ``dynamics.controller.FeedbackController`` (``tracking_law.tracking_controller``)."""
        from gkflight.ocp.tracking_law import tracking_controller      # tracking_law builds on this module
        return tracking_controller(self, aircraft, sensing)

    def save_npz(self, path) -> Path:
        path = Path(path)
        np.savez_compressed(path, format=GAINS_FORMAT, h=self.h, period_steps=self.period_steps, aero=self.aero,
                            strips=np.array(self.strips), state_names=np.array(self.state_names),
                            coordinates=np.array(self.coordinates), inputs=np.array(self.inputs), gains=self.gains,
                            hold_gain=self.hold_gain, hold_cost=self.hold_cost, hold_state=self.hold_state,
                            hold_control=self.hold_control, reference_states=self.reference_states,
                            reference_controls=self.reference_controls,
                            weights=json.dumps(self.weights.as_dict()), source=self.source,
                            circulations=self.circulations)
        return path

    @classmethod
    def load_npz(cls, path, aircraft: Aircraft | None = None) -> "TrackingGains":
        """Gains from :meth:`save_npz`; with ``aircraft``, checked against it (:meth:`check_aircraft`)."""
        with np.load(path) as data:
            if "format" not in data.files or str(data["format"]) != GAINS_FORMAT:
                raise ValueError(f"{path}: not a tracking-gains file (field format != {GAINS_FORMAT!r})")
            gains = cls(h=float(data["h"]), period_steps=int(data["period_steps"]), aero=str(data["aero"]),
                        strips=tuple(int(v) for v in data["strips"]),
                        state_names=tuple(str(v) for v in data["state_names"]),
                        coordinates=tuple(str(v) for v in data["coordinates"]),
                        inputs=tuple(str(v) for v in data["inputs"]),
                        **{k: np.array(data[k]) for k in ("gains", "hold_gain", "hold_cost", "hold_state",
                                                          "hold_control", "reference_states", "reference_controls")},
                        weights=TrackingWeights(**json.loads(str(data["weights"]))), source=str(data["source"]),
                        circulations=str(data["circulations"]) if "circulations" in data.files else "at_rest")
        if aircraft is not None:
            gains.check_aircraft(aircraft)
        return gains


def tracking_gains(aircraft: Aircraft, reference: Reference, weights: TrackingWeights = TrackingWeights(),
                   period_s: float | None = None, hold: OperatingPoint | None = None,
                   circulations: str = "at_rest") -> TrackingGains:
    """Time-varying LQR gains along ``reference`` (module docstring).  ``period_s``: the controller
    period, a whole multiple of the aircraft's step (default the design's h, else the step);
    ``hold``: the final trim (default :func:`final_trim`, started from ``hold_trim.hold_guess``);
    ``circulations`` (the unsteady lifting line's): "at_rest", not fed back, their gains folded into
    the others' through their quasi-steady estimates (:func:`fold_circulations`), or "measured", fed
    back like p."""
    if not isinstance(weights, TrackingWeights):
        raise TypeError(f"weights must be a TrackingWeights, got {type(weights).__name__}")
    if circulations not in CIRCULATION_FEEDBACK:
        raise ValueError(f"circulations must be one of {', '.join(map(repr, CIRCULATION_FEEDBACK))}, "
                         f"got {circulations!r}")
    if abs(reference.h - aircraft.h) > 1e-15:
        raise ValueError(f"{reference.source}: the reference is at h = {reference.h:g} s, "
                         f"the aircraft at {aircraft.h:g} s")
    m = period_steps(aircraft, reference.design_h if period_s is None else period_s)
    step_jac, chart_jac = step_jacobians(aircraft), chart_jacobians(aircraft)     # cached per aircraft
    jacobians = (step_jac, chart_jac)
    hold = hold_trim(aircraft, reference, step_jac) if hold is None else hold
    A_hold, B_hold = linearise_trim(aircraft, hold, m, jacobians)
    hold_gain, hold_cost = infinite_horizon(A_hold, B_hold, *(w[0] for w in weight_matrices(aircraft, weights, m)))
    A, B = linearise_along(aircraft, reference.states, reference.controls, m, jacobians)
    weights_along = weight_matrices(aircraft, weights, m, reference.controls if weights.headroom else None, A.shape[0])
    gains, _ = riccati_recursion(A, B, *weights_along, hold_cost)
    if aircraft.state_layout.n_gamma and circulations == "at_rest":
        hold_gain = fold_circulations(aircraft, hold_gain, circulation_estimates(aircraft, A_hold))
        gains = fold_circulations(aircraft, gains, circulation_estimates(aircraft, A))
    return TrackingGains(h=aircraft.h, period_steps=m, aero=aircraft.aero, strips=design_strips(aircraft.config),
                         state_names=aircraft.state_layout.names,
                         coordinates=tracked_names(aircraft) + memory_names(), inputs=tuple(INPUT_NAMES),
                         gains=gains, hold_gain=hold_gain, hold_cost=hold_cost, hold_state=hold.state.copy(),
                         hold_control=hold.control.copy(), reference_states=np.asarray(reference.states, float),
                         reference_controls=np.asarray(reference.controls, float), weights=weights,
                         source=reference.source, circulations=circulations)


def is_gains_file(path) -> bool:
    """True when ``path`` is a saved :class:`TrackingGains` file (its ``format`` field)."""
    with np.load(path) as data:
        return "format" in data.files and str(data["format"]) == GAINS_FORMAT


def strip_theory_design_reference(aircraft: Aircraft, path, check: bool = True, compile: bool = False,
                                  kind: str = "flight") -> Reference:
    """A design without circulations (strip theory: every shipped design) tracked by an unsteady-
    lifting-line ``aircraft``: the design's flight on this aircraft's strip-theory twin (same case
    file with induced "none", strips, aero and h; ``check``/``compile``/``kind`` as :func:`load_design`) with
    each horseshoe's circulation at rest along it (``aircraft.p0_of_interval``), the design's own p
    kept.  The reference is not a flight of this aircraft: the feedback has to make it fly the
    strip-theory manoeuvre (the induced flow is a model mismatch)."""
    layout = aircraft.state_layout
    twin = build_aircraft(aircraft.config.replace(induced="none"), aero=aircraft.aero, h=aircraft.h,
                          newton_tol=aircraft.newton_tol, max_iter=aircraft.max_iter)
    flight = load_design(twin, path, check=check, compile=compile, kind=kind)
    K, C = flight.steps, flight.controls
    full = np.zeros((K + 1, layout.size))
    full[:, [layout.index(name) for name in twin.state_layout.names]] = flight.states
    rest = np.array(aircraft.p0_of_interval.map(K + 1)(full.T, C[:-2].T, C[1:-1].T)).T
    full[:, layout.gamma] = rest[:, layout.gamma.start - layout.gk.start:]
    return Reference(full, C, aircraft.h, flight.design_h,
                     f"{path} (its strip-theory flight, each circulation at rest along it)")


def design_reference(aircraft: Aircraft, path, check: bool = True, compile: bool = False,
                     kind: str = "flight") -> Reference:
    """The reference of a design file: :func:`load_design`, or with ``check`` on an unsteady-lifting-
    line aircraft a design whose states carry no circulations: :func:`strip_theory_design_reference`.
    ``kind`` (REFERENCE_KINDS): its flight at this aircraft's step, or its own states resampled."""
    if check and aircraft.state_layout.n_gamma:
        with np.load(path) as data:
            states = np.asarray(data["states"]) if "states" in data.files else None
        if states is not None and states.ndim == 2 and saved_layout(aircraft.state_layout, states.shape[1]) is None:
            return strip_theory_design_reference(aircraft, path, check, compile, kind)
    return load_design(aircraft, path, check=check, compile=compile, kind=kind)


def gains_from_file(aircraft: Aircraft, path, period_s: float | None = None,
                    weights: TrackingWeights = TrackingWeights(), compile: bool = False,
                    check: bool = True, reference: str = "flight") -> TrackingGains:
    """The tracker of a file: a saved gains file (checked against ``aircraft``; ``period_s``, if
    given, must be its period) or a design file (:func:`design_reference` with ``check`` and the
    ``reference`` kind, a flight flown by the fast kernel when ``compile``, then :func:`tracking_gains`)."""
    if is_gains_file(path):
        gains = TrackingGains.load_npz(path, aircraft)
        if period_s is not None and period_steps(aircraft, period_s) != gains.period_steps:
            raise ValueError(f"{path}: gains computed for a controller period of {gains.period_s:g} s, "
                             f"not period_s = {period_s:g} s")
        return gains
    return tracking_gains(aircraft, design_reference(aircraft, path, check=check, compile=compile, kind=reference),
                          weights, period_s)
