"""The Pugachev cobra as an optimal-control problem over the aircraft's discrete step.

Problem (docs/ocp.md): start in trimmed level flight at ``speed_m_s``; symmetric
controls (throttle and elevator piecewise linear, symmetric sweep, dihedral and incidence as
cubic Hermite in angle and rate), within the case file's joint angle/rate and flap limits;
the pitch reaches ``pitch_target_deg`` at the interval node nearest ``pitch_time_s``; at the
horizon the aircraft is back in trimmed level flight: pitch within ``final_pitch_tol_deg`` of
the trim's, pitch rate below ``final_pitch_rate_tol``, flight-path angle within
``final_path_tol_deg``, speed within ``final_speed_tol_m_s`` of the start (the passing finish).  The trimmed finish
(``terminal="trim"``, docs/ocp.md): the last node is the step's fixed point at its controls
(:func:`gkflight.ocp.fixed_point.fixed_point_rows`), the wings at the start trim's angles and still, level at a speed in
``trim_speed_band_m_s``.  Minimised: final-altitude deviation, sink after the pitch node,
control effort.

For symmetric flight q = (cos(theta/2), 0, sin(theta/2), 0), so pitch >= target is the
smooth constraint ``q2 cos(target/2) - q0 sin(target/2) >= 0`` (q2 - q0 >= 0 at 90 deg; Euler
pitch saturates at 90 deg and cannot express it).  States are bounded (|omega| <= 20 rad/s,
|v| <= 40 m/s, |q_i| <= 1.1): inactive at the solution, but without them the iterates wander
where the quaternion increment is ill-conditioned.

GK cobra (docs/ocp.md): the same problem with the GK separation p of every strip in
the state (in [0, 1] by the dynamics; the NLP bounds have a margin, SEPARATION_BOUND_MARGIN).
A homotopy in the delays: t1, t2 of every surface scaled by lambda (``delay_scale``), an NLP
parameter of one build (:func:`gkflight.ocp.strategy.solve_homotopy`), from near 0 (p follows p0: the quasistatic
limit, started from a converged quasistatic design with p = p0 along it,
:func:`gkflight.ocp.warm_start.guess_from_quasistatic`) to 1, each step warm-started primal-dual from the last.
With the unsteady lifting line (``induced = "unsteady-lifting-line"``) the state carries the
circulations too: explicit states like p, bounded loosely (:func:`aerodynamic_state_bounds`).

The problem definition is here; the solver is :mod:`gkflight.ocp.transcription`, the solve
strategies :mod:`gkflight.ocp.strategy` and the evaluation of a design :mod:`gkflight.ocp.evaluation`.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np

from gkflight.dynamics.aircraft import CONTROLS, Aircraft
from gkflight.dynamics.airframe import JOINT_NAMES
from gkflight.dynamics.quaternion import symmetric_pitch as pitch_of  # pitch of symmetric flight (beyond 90 deg)

from .fixed_point import fixed_point_rows
from .nlp import ipopt_options, scaled_constraint_tolerance
from .state_reduction import FIXED_POINT_ROW, LATERAL_STATES, carried_states, embed_states, saved_layout, state_embedding
from .transcription import ControlChannel, MultipleShooting, NodeConstraint, ShootingSolution, StepModel
from .trim import level_flight_start

__all__ = ["CIRCULATION_BOUND_LIFT", "CIRCULATION_NOMINAL_M2_S", "DELAY_SURFACES", "LATERAL_STATES", "LIMIT_MARGIN",
           "SEPARATION_BOUND_MARGIN", "TERMINALS", "TRIM_FIELDS", "TRIM_THROTTLE_MARGIN",
           "CobraProblem", "CobraSpec", "aerodynamic_state_bounds", "build_cobra", "control_effort",
           "delay_scaled_parameters", "check_designable", "has_parametric_step", "longitudinal_model", "pitch_of",
           "node_row_reader", "shooting_model", "surface_channel", "symmetric_channels"]


@dataclass(frozen=True)
class CobraSpec:
    """Options of the cobra problem (SI; ``_deg`` in degrees)."""

    speed_m_s: float = 15.0
    altitude_m: float = 100.0
    horizon_s: float = 3.5
    h: float = 0.01
    steps_per_interval: int = 10
    pitch_target_deg: float = 90.0
    pitch_time_s: float = 1.2
    final_pitch_tol_deg: float = 3.0
    final_pitch_rate_tol: float = 0.05
    final_path_tol_deg: float = 3.0
    final_speed_tol_m_s: float = 1.5
    omega_max: float = 20.0
    speed_max: float = 40.0
    quaternion_max: float = 1.1
    weight_altitude: float = 1.0      # per m^2 of final-altitude change
    weight_sink: float = 1.0          # per (m/s)^2 s of vertical speed after the pitch node
    weight_effort: float = 0.1        # on the normalised control rates, per s
    #: GK: the delay scales lambda of the homotopy (t1, t2 of every surface times lambda), last 1
    homotopy_scales: tuple = (0.01, 0.1, 0.3, 0.6, 1.0)
    #: the finish: "passing" (the final_* tolerances about the start trim) or "trim" (the last node
    #: is the step's fixed point at the last controls, wing rates 0, level at a speed in the band)
    terminal: str = "passing"
    trim_speed_band_m_s: tuple | None = None
    trim_flight_path_deg: float = 0.0
    trim_fixed_point_tol: float = 1e-9     # max |step(x, c, c, c) - x - [h v, 0]| a design must reach
    hold_s: float = 3.0                    # the flight studies fly on this long after the horizon

    def __post_init__(self):
        for name in ("speed_m_s", "horizon_s", "h", "pitch_time_s", "omega_max", "speed_max"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"cobra option {name} must be positive, got {value}")
        if not 0 < self.pitch_target_deg < 180:
            raise ValueError(f"pitch_target_deg must be in (0, 180), got {self.pitch_target_deg}")
        if self.pitch_time_s >= self.horizon_s:
            raise ValueError(f"pitch_time_s = {self.pitch_time_s} must lie inside the horizon {self.horizon_s} s")
        scales = tuple(float(v) for v in self.homotopy_scales)
        if not scales or scales[0] <= 0 or scales[-1] != 1.0 or any(a >= b for a, b in zip(scales, scales[1:])):
            raise ValueError(f"homotopy_scales must increase from > 0 to 1, got {self.homotopy_scales}")
        object.__setattr__(self, "homotopy_scales", scales)
        if self.terminal not in TERMINALS:
            raise ValueError(f"terminal must be one of {TERMINALS}, got {self.terminal!r}")
        if self.terminal == "trim":
            band = self.trim_speed_band_m_s
            low, high = band if band is not None and len(band) == 2 else (math.nan, math.nan)
            if not (math.isfinite(low) and math.isfinite(high) and 0 < low < high):
                raise ValueError(f"terminal='trim' needs trim_speed_band_m_s = (low, high) with 0 < low < high, "
                                 f"got {band}")
            object.__setattr__(self, "trim_speed_band_m_s", (float(low), float(high)))
            if not abs(self.trim_flight_path_deg) < 90:
                raise ValueError(f"trim_flight_path_deg must be in (-90, 90), got {self.trim_flight_path_deg}")
            for name in ("trim_fixed_point_tol", "hold_s"):
                if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                    raise ValueError(f"cobra option {name} must be >= 0, got {getattr(self, name)}")

    @property
    def n_intervals(self) -> int:
        return int(round(self.horizon_s / (self.h * self.steps_per_interval)))

    def as_dict(self) -> dict:
        """The options; the passing finish leaves out the trimmed finish's fields (as before they existed)."""
        out = asdict(self)
        if self.terminal == "passing":
            for name in ("terminal",) + TRIM_FIELDS:
                out.pop(name)
        return out


TERMINALS = ("passing", "trim")
#: the CobraSpec fields of the trimmed finish
TRIM_FIELDS = ("trim_speed_band_m_s", "trim_flight_path_deg", "trim_fixed_point_tol", "hold_s")
#: the trimmed finish's throttle lies in [m, 1 - m]: feedback about the trim keeps authority in
#: both directions (an optimum otherwise rides the limit, and the tracker's hold saturates)
TRIM_THROTTLE_MARGIN = 0.02


#: Surfaces whose GK delays the homotopy scales (names of the aircraft's parameter layout).
DELAY_SURFACES = ("left_wing", "right_wing", "horizontal_tail", "vertical_tail")


def has_parametric_step(aircraft: Aircraft) -> bool:
    """True when the aircraft offers its step with the parameters as inputs (``aircraft.parametric``)."""
    return hasattr(type(aircraft), "parametric")


def delay_scaled_parameters(aircraft: Aircraft, scale):
    """The aircraft's nominal parameter vector (``aircraft.parameter_layout``) with the delays
    t1, t2 of every surface multiplied by ``scale`` (a number or a CasADi symbol)."""
    layout = aircraft.parameter_layout
    nominal = layout.nominal
    scaled = [layout.index(f"{surface}.{name}") for surface in DELAY_SURFACES for name in ("t1", "t2")]
    if isinstance(scale, (ca.SX, ca.MX)):
        vector = type(scale)(ca.DM(nominal))
        for i in scaled:   # building only
            vector[i] = scale * nominal[i]
        return vector
    vector = nominal.copy()
    vector[scaled] *= float(scale)
    return vector


def longitudinal_model(aircraft: Aircraft, delay_homotopy: bool = False, mirror: bool = True) -> tuple:
    """(StepModel, kept indices): the step restricted to symmetric flight (:func:`shooting_model`)."""
    return shooting_model(aircraft, delay_homotopy, lateral=False, mirror=mirror)


def check_designable(aircraft: Aircraft) -> None:
    """ValueError for the state groups the designers cannot take yet: lagged GK drive angles (the
    warm starts, bounds and the mirror reduction do not know them)."""
    layout = aircraft.state_layout
    if layout.n_lag:
        raise ValueError(f"the designer does not take lagged-angle drives (gk_drive 'lag' or 'pade') yet: strips "
                         f"{layout.lagged[0]}.. carry lagged angles; design with sections of gk_drive 'taylor'")


def shooting_model(aircraft: Aircraft, delay_homotopy: bool = False, lateral: bool = True,
                   mirror: bool = True) -> tuple:
    """(StepModel, kept indices): the step of every state (``lateral``), or restricted to symmetric flight.

    With mirror-symmetric controls and a symmetric state, the lateral entries (r_east, q1,
    q3, v_east, omega_x, omega_z) and their defect rows (aligned with the state layout) are
    exactly zero, and every GK state p equals its mirror image's (right wing = left wing, the
    tail's starboard half = its port half), so the transcription carries only the longitudinal
    states and (``mirror``; False: every p, the layout of design files saved before) one p of
    each mirror pair (:mod:`gkflight.ocp.state_reduction`): the step sees the full state, the
    duplicates copied from their images, and its rows of the carried states are kept.  Removing
    the decoupled lateral subspace halves the state and keeps IPOPT from regularising the
    Hessian for lateral directions that never move; the mirror duplicates' rows repeat their
    images' (the trimmed finish's fixed-point rows too).

    ``delay_homotopy``: the step takes the delay scale lambda as its model parameter (the
    aircraft's parametric step at :func:`delay_scaled_parameters`, no wind).
    """
    layout = aircraft.state_layout
    check_designable(aircraft)
    kept = carried_states(layout, lateral, mirror)
    n, embed = len(kept), state_embedding(layout, kept)

    def functions(kind):
        x, xn = kind.sym("x", n), kind.sym("x_next", n)
        cs = [kind.sym(name, CONTROLS.size) for name in ("c_prev", "c", "c_next")]
        if not delay_homotopy:
            own = aircraft if lateral else aircraft.symmetric  # symmetric flight: the images reflected
            return x, xn, cs, [], own.defect, own.step
        scale = kind.sym("delay_scale")
        parameters, calm = delay_scaled_parameters(aircraft, scale), kind.zeros(3)
        parametric = aircraft.parametric if lateral else aircraft.symmetric_parametric
        return (x, xn, cs, [scale], lambda *a: parametric.defect(*a, parameters, calm, calm),
                lambda *a: parametric.step(*a, parameters, calm, calm))
    x, xn, cs, delay_scale, defect, _ = functions(ca.SX)
    residual = ca.Function("longitudinal_defect", [x, xn, *cs, *delay_scale], [defect(embed(x), embed(xn), *cs)[list(kept)]],
                           {"cse": True})
    xm, _, cm, delay_scale_m, _, step_of = functions(ca.MX)
    step = ca.Function("longitudinal_step", [xm, *cm, *delay_scale_m], [step_of(embed(xm), *cm)[0][list(kept)]])
    model = StepModel(n, CONTROLS.size, aircraft.h, residual=residual, step=step,
                      state_names=tuple(layout.names[i] for i in kept), n_params=len(delay_scale))
    return model, kept


#: The GK separation p is bounded to [-m, 1 + m].  The update is a convex combination of p and
#: p0 in [0, 1], so p stays in [0, 1] on the dynamics; bounds at exactly 0 and 1 are degenerate
#: there (fully separated or attached strips sit on them for many steps, which an interior point
#: method can only approach: large bound multipliers).  Measured (12 strips, lambda = 0.01 from
#: the quasistatic design): 43 and 30 iterations with [0, 1], 12 with this margin.
SEPARATION_BOUND_MARGIN = 0.05

#: The unsteady lifting line's circulations: the NLP variables' scale (a wing strip's Gamma in
#: level flight at 15 m/s, m^2/s), and their bound |Gamma_i| <= 1/2 V_max c_i C with this C (a
#: section lift coefficient no strip reaches: inactive, it keeps the iterates off wild flows)
CIRCULATION_NOMINAL_M2_S = 0.5
CIRCULATION_BOUND_LIFT = 3.0


def aerodynamic_state_bounds(aircraft: Aircraft, names, speed_max: float) -> tuple:
    """(lower, upper, nominal) of the carried states ``names`` that are aerodynamic states: p in
    [-m, 1 + m] (SEPARATION_BOUND_MARGIN), Gamma within the Kutta-Joukowski bound of
    CIRCULATION_BOUND_LIFT at ``speed_max`` on its horseshoe's chord, scaled by
    CIRCULATION_NOMINAL_M2_S; the other states unbounded (+-inf, nominal 1)."""
    n = len(names)
    lower, upper, nominal = np.full(n, -np.inf), np.full(n, np.inf), np.ones(n)
    chords = dict(zip(aircraft.state_layout.circulations, _horseshoe_chords(aircraft)))
    for j, name in enumerate(names):
        if name.startswith("p:"):
            lower[j], upper[j] = -SEPARATION_BOUND_MARGIN, 1.0 + SEPARATION_BOUND_MARGIN
        elif name.startswith("gamma:"):
            bound = 0.5 * speed_max * chords[name[len("gamma:"):]] * CIRCULATION_BOUND_LIFT
            lower[j], upper[j], nominal[j] = -bound, bound, CIRCULATION_NOMINAL_M2_S
    return lower, upper, nominal


def _horseshoe_chords(aircraft: Aircraft) -> np.ndarray:
    """The chord (m) of every horseshoe of the unsteady lifting line: the strips', then the
    carry-through's (the wing's root chord); empty without it."""
    if not aircraft.state_layout.n_gamma:
        return np.zeros(0)
    return np.concatenate([s.chord_m for s in aircraft.strips] + [[aircraft.config.wing.root_chord_m]])


#: Margin (rad, rad/s, throttle) by which the design stays inside the case file's limits:
#: IPOPT relaxes bounds by 1e-8 relative, and the simulator's limit check has no tolerance.
LIMIT_MARGIN = 1e-7


def surface_channel(aircraft: Aircraft, name: str) -> ControlChannel:
    """The linear channel of ``name`` ("throttle", "elevator" or "rudder"), bounded in value and
    rate by the case file's limits less ``LIMIT_MARGIN`` (an absent rate limit: no rate rows)."""
    config, m = aircraft.config, LIMIT_MARGIN
    if name == "throttle":
        low, high, nominal = m, 1.0 - m, 0.5
    elif name in ("elevator", "rudder"):
        surface = config.horizontal_tail if name == "elevator" else config.vertical_tail
        low, high, nominal = -math.radians(surface.flap_limit_deg) + m, math.radians(surface.flap_limit_deg) - m, 0.3
    else:
        raise ValueError(f"name must be 'throttle', 'elevator' or 'rudder', got {name!r}")
    rate = config.rate_limit(name) - m
    if math.isinf(rate):
        return ControlChannel(name, (CONTROLS.index(name),), low, high, nominal=nominal)
    return ControlChannel(name, (CONTROLS.index(name),), low, high, nominal=nominal, rate_lower=-rate,
                          rate_upper=rate, rate_nominal=rate)


def symmetric_channels(aircraft: Aircraft) -> list:
    """throttle, elevator (linear, :func:`surface_channel`); sweep, dihedral, incidence (Hermite,
    both wings, with rates), bounded by the case file's angle, rate and throttle limits less
    ``LIMIT_MARGIN`` (at every time)."""
    m = LIMIT_MARGIN
    channels = [surface_channel(aircraft, "throttle"), surface_channel(aircraft, "elevator")]
    limits = aircraft.config.wing.limits
    for joint in JOINT_NAMES:
        low, high = (math.radians(a) for a in limits.angle_limits_deg(joint))
        rate = math.radians(limits.rate_limit_deg_s(joint)) - m
        targets = tuple(CONTROLS.index(f"{joint}_{side}") for side in ("left", "right"))
        rates = tuple(CONTROLS.index(f"{joint}_{side}_rate") for side in ("left", "right"))
        channels.append(ControlChannel(joint, targets, low + m, high - m, nominal=0.5,
                                       kind="hermite",
                                       rate_targets=rates, rate_lower=-rate, rate_upper=rate,
                                       rate_nominal=rate))
    return channels


@dataclass(frozen=True)
class CobraProblem:
    """A built cobra transcription with its start (trim) and the indices it uses."""

    aircraft: Aircraft
    spec: CobraSpec
    transcription: MultipleShooting
    x0: np.ndarray
    trim_control: np.ndarray
    pitch_node_step: int
    trim_pitch: float
    kept_states: tuple          # indices of the aircraft state the transcription carries
    delay_homotopy: bool = False   # the delay scale lambda is the NLP parameter (GK)

    def full_states(self, states) -> np.ndarray:
        """Aircraft states (n, layout.size) from the transcription's (lateral entries 0, mirror
        duplicates of p copied, :func:`~gkflight.ocp.state_reduction.embed_states`), or from a
        saved design's states of another carried layout (told by their count, ``saved_layout``)."""
        layout, states = self.aircraft.state_layout, np.atleast_2d(states)
        kept = self.kept_states if states.shape[1] == len(self.kept_states) else saved_layout(layout, states.shape[1])
        if kept is None:
            raise ValueError(f"states have {states.shape[1]} columns; this problem carries {len(self.kept_states)}")
        return embed_states(layout, kept, states)

    def model_parameter(self, delay_scale=None):
        """The transcription's model parameter at ``delay_scale`` (default 1; None without the homotopy)."""
        return [1.0 if delay_scale is None else float(delay_scale)] if self.delay_homotopy else None

    def initial_guess(self, delay_scale=None) -> np.ndarray:
        """A rollout of the trim controls (level flight) from the start."""
        ms = self.transcription
        values = {ch.name: self.trim_control[ch.targets[0]] for ch in ms.channels}
        return ms.initial_guess(self.x0[list(self.kept_states)], ms.coefficients_from_channels(values),
                                self.model_parameter(delay_scale))

    def solve(self, guess=None, *, lam_x=None, lam_g=None, warm_start: bool = False, tol: float = 1e-6,
              constr_viol_tol: float = 1e-10, max_iter: int = 500, verbose: bool = False, solver: str = "ipopt",
              delay_scale=None, **ipopt_extra) -> ShootingSolution:
        """Solve from ``guess`` (w array or a ShootingSolution; default the trim rollout);
        ``warm_start``: IPOPT's warm-start settings for a guess with multipliers;
        ``delay_scale``: lambda of the GK delay homotopy (default 1, the real delays).  ``constr_viol_tol``
        holds on every row unscaled, or at the row's round-off level where that is larger
        (:func:`~gkflight.ocp.nlp.scaled_constraint_tolerance`).  No bound is relaxed
        (``bound_relax_factor`` 0: relaxed, an active row such as the pitch target converges onto its
        bound moved out by the tolerance)."""
        if delay_scale is not None and not self.delay_homotopy:
            raise ValueError("delay_scale needs a GK cobra built with delay_homotopy=True")
        guess, ms = self.initial_guess(delay_scale) if guess is None else guess, self.transcription
        y = guess.y if isinstance(guess, ShootingSolution) else np.ravel(guess) / ms.nominal
        if not ms.constraints_scaled and y.size == ms.n_w:
            ms.scale_constraints(y, self.model_parameter(delay_scale))   # at the guess, as the first solve would
        extra = dict(constr_viol_tol=scaled_constraint_tolerance(constr_viol_tol, ms.row_scale(), y),
                     bound_relax_factor=0.0, mu_strategy="adaptive")
        if warm_start:
            extra.update(warm_start_init_point="yes", mu_init=1e-6, warm_start_bound_push=1e-8,
                         warm_start_mult_bound_push=1e-8, warm_start_slack_bound_push=1e-8)
        extra.update(ipopt_extra)   # IPOPT options by name override the defaults above
        options = ipopt_options(verbose=verbose, max_iter=max_iter, tol=tol, **extra)
        return self.transcription.solve(guess, lam_x=lam_x, lam_g=lam_g, options=options, solver=solver,
                                        model_parameter=self.model_parameter(delay_scale))


def build_cobra(aircraft: Aircraft, spec: CobraSpec = CobraSpec(), form: str = "residual",
                compile_kernels: bool = False, delay_homotopy: bool | None = None, kernel_blocks=1,
                compile_flags=None, mirror: bool = True) -> CobraProblem:
    """The cobra OCP of ``spec`` on ``aircraft`` (its h must equal spec.h).  ``delay_homotopy``
    (default: for GK aerodynamics): the GK delays scaled by an NLP parameter (``solve(...,
    delay_scale=)``, :func:`gkflight.ocp.strategy.solve_homotopy`).  ``compile_kernels``, ``kernel_blocks``,
    ``compile_flags``: the derivative kernels C-compiled, split into blocks
    (:class:`~gkflight.ocp.transcription.MultipleShooting`; "auto" for large aircraft).  ``mirror``
    False: every GK state p carried (:func:`shooting_model`; the layout of files saved before)."""
    if abs(aircraft.h - spec.h) > 1e-15:
        raise ValueError(f"aircraft step h = {aircraft.h} differs from the cobra's h = {spec.h}")
    gk = aircraft.state_layout.n_p > 0
    delay_homotopy = (gk and has_parametric_step(aircraft)) if delay_homotopy is None else bool(delay_homotopy)
    if delay_homotopy and not gk:
        raise ValueError("delay_homotopy needs GK aerodynamics (aero='gk')")
    if delay_homotopy and not has_parametric_step(aircraft):
        raise ValueError("delay_homotopy needs the aircraft's parametric step (aircraft.parametric)")
    layout = aircraft.state_layout
    x0, trim = level_flight_start(aircraft, spec.speed_m_s, altitude=spec.altitude_m)
    trim_pitch = float(pitch_of(x0[layout.q]))
    N, M = spec.n_intervals, spec.steps_per_interval
    K = N * M
    model, kept = longitudinal_model(aircraft, delay_homotopy, mirror)
    n_x = model.n_x

    def index(name):
        return kept.index(layout.index(name))
    lower, upper, nominal = aerodynamic_state_bounds(aircraft, [layout.names[i] for i in kept], spec.speed_max)
    for name in ("q0", "q2"):
        lower[index(name)], upper[index(name)] = -spec.quaternion_max, spec.quaternion_max
    for name in ("v_north", "v_down"):
        i = index(name)
        lower[i], upper[i], nominal[i] = -spec.speed_max, spec.speed_max, spec.speed_m_s
    i = index("omega_y")
    lower[i], upper[i] = -spec.omega_max, spec.omega_max
    for name in ("r_north", "r_down"):
        nominal[index(name)] = 10.0

    iq0, iq2, ivd, ird = index("q0"), index("q2"), index("v_down"), index("r_down")
    pitch_node = int(round(spec.pitch_time_s / (spec.h * M))) * M
    half = math.radians(spec.pitch_target_deg) / 2
    xs, cs = ca.SX.sym("x", n_x), ca.SX.sym("c", CONTROLS.size)
    pitch_reached = NodeConstraint("pitch_target", ca.Function(
        "pitch_reached", [xs, cs], [xs[iq2] * math.cos(half) - xs[iq0] * math.sin(half)]), 0.0, np.inf,
        steps=[pitch_node])

    def objective(view):
        T = view.interval_duration
        x_end = view.state(K)
        f = spec.weight_altitude * (x_end[ird] - x0[layout.index("r_down")]) ** 2
        after = [k for k in view.state_steps if k > pitch_node and k % M == 0]
        f += spec.weight_sink * T * sum(view.state(k)[ivd] ** 2 for k in after)
        return f + spec.weight_effort * T * control_effort(view, view_channels, T)

    view_channels = symmetric_channels(aircraft)
    index_of = {name: index(name) for name in ("q0", "q2", "v_north", "v_down", "omega_y")}
    extra = (_passing_finish(spec, K, index_of, trim_pitch) if spec.terminal == "passing" else
             _trimmed_finish(spec, K, fixed_point_rows(aircraft, model, kept, delay_homotopy), index_of, view_channels,
                             trim))
    ms = MultipleShooting(model, view_channels, trim, N, M, form=form, x_initial=x0[list(kept)], objective=objective,
                          constraints=[pitch_reached], extra_constraints=extra, state_lower=lower,
                          state_upper=upper, state_nominal=nominal, fix_initial_controls=True,
                          compile_kernels=compile_kernels, kernel_blocks=kernel_blocks, compile_flags=compile_flags,
                          model_parameter=[1.0] if delay_homotopy else None,
                          name="cobra_gk" if gk else "cobra")
    return CobraProblem(aircraft, spec, ms, x0, trim, pitch_node, trim_pitch, kept, delay_homotopy)


def _passing_finish(spec: CobraSpec, K: int, index: dict, trim_pitch: float) -> list:
    """The passing finish at step K: pitch, pitch rate, flight path and speed within the final_*
    tolerances of the start trim's (extra constraints of the view)."""
    iq0, iq2, ivn, ivd, iwy = (index[n] for n in ("q0", "q2", "v_north", "v_down", "omega_y"))

    def final_pitch(view):
        x = view.state(K)
        return pitch_of(ca.vertcat(x[iq0], 0, x[iq2], 0)) - trim_pitch

    def final_path(view):
        x = view.state(K)
        return ca.atan2(-x[ivd], x[ivn])

    def final_speed(view):
        x = view.state(K)
        return ca.sqrt(x[ivn] ** 2 + x[ivd] ** 2) - spec.speed_m_s

    tol_pitch, tol_path = math.radians(spec.final_pitch_tol_deg), math.radians(spec.final_path_tol_deg)
    return [("final_pitch", final_pitch, -tol_pitch, tol_pitch),
            ("final_pitch_rate", lambda v: v.state(K)[iwy], -spec.final_pitch_rate_tol, spec.final_pitch_rate_tol),
            ("final_flight_path", final_path, -tol_path, tol_path),
            ("final_speed", final_speed, -spec.final_speed_tol_m_s, spec.final_speed_tol_m_s)]


def control_effort(view, channels, T: float):
    """The effort sum: over the channels, the squared normalised rates (Hermite: the node rates;
    linear: the node differences over the interval length T); times T it is the integral."""
    effort = 0
    for channel in channels:
        if channel.hermite:
            effort += ca.sumsqr(view.channel_rates[channel.name]) / channel.rate_nominal ** 2
        else:
            effort += ca.sumsqr(ca.diff(view.channel_values[channel.name])) / (channel.nominal ** 2 * T)
    return effort


def node_row_reader(rows: ca.Function, K: int):
    """row(view, name): output ``name`` of ``rows`` at node K of a view, with one call of the
    rows per view (every named row reads the same call)."""
    calls = {}

    def row(view, name):
        if id(view) not in calls:
            calls[id(view)] = rows.call({"x": view.state(K), "c": view.control(K)})
        return calls[id(view)][name]
    return row


def _trimmed_finish(spec: CobraSpec, K: int, rows: ca.Function, index: dict, channels, trim_control) -> list:
    """The trimmed finish at step K (extra constraints of the view): the last node's state is
    the step's fixed point at the last node's controls (``fixed_point_rows`` = 0: the trim's
    unknowns -- pitch, speed, throttle, elevator -- are the last node's variables; the rudder
    stays at the start trim's 0 of symmetric flight), the wing angles there are the start
    trim's (``trim_control``: the trim of ``ocp.trim.level_flight_start``, wing angles fixed) and
    their rates 0 (so the held controls are those controls), the flight path is ``trim_flight_path_deg`` and the speed
    lies in ``trim_speed_band_m_s``, the throttle inside its limits by ``TRIM_THROTTLE_MARGIN``."""
    ivn, ivd = index["v_north"], index["v_down"]
    gamma = math.radians(spec.trim_flight_path_deg)
    low, high = spec.trim_speed_band_m_s
    row = node_row_reader(rows, K)
    out = [(f"{FIXED_POINT_ROW}{name}", lambda v, name=name: row(v, name), 0, 0) for name in rows.name_out()]
    for ch in channels:
        if ch.hermite:
            angle = float(trim_control[ch.targets[0]])
            out += [(f"trim_final_angle.{ch.name}", lambda v, ch=ch: v.channel_values[ch.name][v.n_intervals],
                     angle, angle),
                    (f"trim_final_rate.{ch.name}", lambda v, ch=ch: v.channel_rates[ch.name][v.n_intervals], 0, 0)]
    out += [("trim_flight_path", lambda v: v.state(K)[ivn] * math.sin(gamma) + v.state(K)[ivd] * math.cos(gamma), 0, 0),
            ("trim_speed", lambda v: ca.sqrt(v.state(K)[ivn] ** 2 + v.state(K)[ivd] ** 2), low, high),
            ("trim_throttle", lambda v: v.channel_values["throttle"][v.n_intervals], TRIM_THROTTLE_MARGIN,
             1.0 - TRIM_THROTTLE_MARGIN)]
    return out
