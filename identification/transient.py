"""Identification of the GK delays t1, t2 (semichord units) from force time histories.

Along each measured alpha(t_n) the lag is rolled out with the exact discrete update of
:func:`gkflight.dynamics.aerofoil.p_update`, inputs frozen at the interval midpoints (second order):

    p_{n+1} = p0* + (p_n - p0*) exp(-h / tau1),   p0* = p0(alpha_{n+1/2} - tau2 alpha_dot_{n+1/2}),
    tau1 = t1 b / U,  tau2 = t2 b / U,

with alpha_dot from a periodic Fourier fit of the measured alpha (periodic records) or
finite differences.  A periodic record (one cycle) is rolled out over ``cycles`` repetitions
from p = p0(alpha_0) and the last cycle is scored.  The start-up transient decays by
exp(-T/tau1) = exp(-2 pi / (k t1)) per cycle: negligible at k = 0.01, but about 4e-3 at
k = 0.15 with t1 ~ 7.4.  The default cycles = 4 leaves (4e-3)^3 ~ 1e-7 of it in the scored
cycle (2 cycles left 4e-3, which moved the Glasgow t1 by 0.1%).  The scores (fit and validation
records) roll a periodic record out until the transient is below 1e-6 (:func:`scoring_cycles`):
at high k it decays slowly (exp(-2 pi / (k t1)) is 0.47 per cycle at k = 1.4, t1 = 6).  The rollout is built symbolically once (CasADi SX) and

    min_{t1, t2}  sum_records sum_n (C(alpha_n, p_n) - C_n)^2

is solved by IPOPT through :func:`gkflight.ocp.nlp.solve_nlp` (exact derivatives).  Approximate 95% intervals from the Gauss-Newton
covariance  cov = s^2 (J^T J)^-1,  s^2 = SSE / (m - n)  (optimistic: residuals of a loop are
correlated).

The fitted coefficient C is the normal force (``target="normal"``, cn = cl cos a + cd sin a)
or the lift.  The section model is either a given :class:`AerofoilParameters` or, with
:func:`fit_section_to_record`, re-identified from a quasi-steady record: the target
coefficient itself as one GK coefficient (held in the ``lift`` slot of a section model),
C = p (E a + F) + (1 - p) A sin(|a| + D), p0 with width w_plus (leading edge only: the
records stay below 90 deg); its ``valid_alpha_deg`` is the range of alpha in the records it
was fitted to.

With ``added_mass`` (:class:`SectionModel`) Theodorsen's non-circulatory load of the measured
motion is added to the modelled coefficient, C = C_GK(alpha, p) + C_nc (lift: c_l,nc; normal force:
c_l,nc cos(alpha), the load acting along the lift as in the aircraft's step), with
:func:`gkflight.dynamics.added_mass.pitching_coefficients` (pitch about the quarter chord, alpha_dot
and alpha_ddot from the same periodic Fourier fit or finite differences).  It does not depend on
t1, t2: the delays are fitted to what the circulatory model has to explain.  The quasistatic
baseline of the scores stays steady (p = p0(alpha), no added mass).

With the section's ``gk_drive`` "lag" or "pade" the rollout carries the lagged angle x as well
(:func:`gkflight.dynamics.angle_lag.lag_drive_update`, the same midpoint inputs; x starts at alpha_0);
its start-up transient decays with tau2 = t2 b / U (or tau2 / 2), so the periodic repetitions count
the slower of tau1, tau2, and t2 is bounded below by 0.01 (a lag needs a time).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from gkflight.dynamics.added_mass import pitching_coefficients
from gkflight.dynamics.aerofoil import (AerofoilParameters, CoefficientShape, coefficients, has_symbolic_entries, mixed, p0,
                               p_update, thin_symmetric_section, time_constants)
from gkflight.dynamics.angle_lag import lag_drive_update, uses_angle_lag
from gkflight.dynamics.backend import ops_for
from gkflight.identification.data import TimeHistory
from gkflight.ocp.nlp import ipopt_options, solve_nlp

__all__ = ["TARGETS", "DELAY_COUNT", "DELAYS", "SHAPE", "SHAPE_BOUNDS", "DELAY_BOUNDS", "delay_bounds", "SectionModel",
           "measured_target", "alpha_rate",
           "alpha_acceleration", "noncirculatory_target", "rollout_record", "quasistatic_prediction",
           "record_coverage_deg", "fit_section_to_record", "RecordScore", "SCORE_PERIODIC_TOLERANCE", "scoring_cycles",
           "TransientFit", "score_record", "AT_BOUND_TOLERANCE", "not_identified", "fit_delays", "identify_delays"]

TARGETS = ("normal", "lift")
#: Layout of the delay fit's unknowns: x = (t1, t2[, A, D, E, F, w_plus of the section shape]).
DELAY_COUNT = 2
DELAYS = slice(0, DELAY_COUNT)
SHAPE = slice(DELAY_COUNT, None)
#: Bounds of the re-identified section shape (A, D, E, F, w_plus).
SHAPE_BOUNDS = ((0.0, 5.0), (-math.pi, math.pi), (0.0, 20.0), (-1.0, 1.0), (0.2, 6.0))
#: Default bounds of (t1, t2) per ``gk_drive``: the lag drive needs t2 > 0 (t2 = 0 is the Taylor drive undelayed).
DELAY_BOUNDS = {"taylor": ((0.01, 50.0), (0.0, 50.0)), "lag": ((0.01, 50.0), (0.01, 50.0)),
                "pade": ((0.01, 50.0), (0.01, 50.0))}


def delay_bounds(params: AerofoilParameters) -> tuple:
    """The default bounds of (t1, t2) of a section (:data:`DELAY_BOUNDS` of its ``gk_drive``)."""
    return DELAY_BOUNDS[params.gk_drive]


# ----------------------------------------------------------------------------------------
# section model of the fitted coefficient
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SectionModel:
    """What is compared with the measured coefficient.

    ``direct``: ``parameters.lift`` models the target coefficient itself (re-identified from
    a record); otherwise the target is built from the section's cl, cd.  ``added_mass``: the
    non-circulatory load of the motion is added (:func:`noncirculatory_target`).
    """

    parameters: AerofoilParameters
    target: str = "normal"
    direct: bool = False
    description: str = ""
    added_mass: bool = False

    def __post_init__(self):
        if self.target not in TARGETS:
            raise ValueError(f"target must be one of {TARGETS}, got {self.target!r}")
        if not isinstance(self.added_mass, bool):
            raise ValueError(f"added_mass must be True or False, got {self.added_mass!r}")

    def coefficient(self, alpha, p, params: AerofoilParameters | None = None):
        """The target coefficient at (alpha, p); ``params`` overrides (e.g. symbolic t1, t2)."""
        params = params or self.parameters
        if self.direct:
            return mixed(alpha, p, params.lift, params)
        cl, cd, _ = coefficients(alpha, p, params)
        if self.target == "lift":
            return cl
        op = ops_for(alpha)
        return cl * op.cos(alpha) + cd * op.sin(alpha)  # cn = cl cos a + cd sin a


def noncirculatory_target(record: TimeHistory, model: SectionModel) -> np.ndarray:
    """The target's non-circulatory part at the samples of ``record``: c_l,nc (lift) or
    c_l,nc cos(alpha) (normal force); zeros without ``model.added_mass``."""
    if not model.added_mass:
        return np.zeros(len(record))
    cl, _ = pitching_coefficients(record.alpha, alpha_rate(record), alpha_acceleration(record), record.airspeed,
                                  record.semichord)
    return cl if model.target == "lift" else cl * np.cos(record.alpha)


def measured_target(record: TimeHistory, target: str) -> np.ndarray:
    return record.normal_force() if target == "normal" else record.cl


# ----------------------------------------------------------------------------------------
# kinematics along a record
# ----------------------------------------------------------------------------------------
def alpha_rate(record: TimeHistory, harmonics: int = 4) -> np.ndarray:
    """d alpha / dt: periodic Fourier fit (``harmonics`` harmonics) or finite differences."""
    if record.periodic:
        if record.frequency_hz is None:
            raise ValueError(f"{record.source}: a periodic record needs frequency_hz")
        n = len(record.alpha)
        spectrum = np.fft.rfft(record.alpha)
        orders = np.arange(len(spectrum))
        spectrum[orders > harmonics] = 0.0
        omega = 2 * math.pi * record.frequency_hz
        return np.fft.irfft(1j * orders * omega * spectrum, n)
    return np.gradient(record.alpha, record.time)


def alpha_acceleration(record: TimeHistory, harmonics: int = 4) -> np.ndarray:
    """d^2 alpha / dt^2: from the same periodic Fourier fit as :func:`alpha_rate`, or finite
    differences of its finite-difference rate."""
    if record.periodic:
        if record.frequency_hz is None:
            raise ValueError(f"{record.source}: a periodic record needs frequency_hz")
        spectrum = np.fft.rfft(record.alpha)
        orders = np.arange(len(spectrum))
        spectrum[orders > harmonics] = 0.0
        omega = 2 * math.pi * record.frequency_hz
        return np.fft.irfft(-(orders * omega) ** 2 * spectrum, len(record.alpha))
    return np.gradient(alpha_rate(record), record.time)


def _steps(record: TimeHistory, cycles: int):
    """(alpha, alpha_dot, step h) per rollout step, and the slice of steps that is scored.

    Inputs are frozen at the interval midpoints (alpha_n + alpha_n+1) / 2, which makes the
    exponential update second order in h (start-of-step inputs would lag by h / 2)."""
    rate = alpha_rate(record)
    n = len(record.alpha)
    if record.periodic:
        h = np.full(n, 1.0 / (n * record.frequency_hz))
        repeat = max(int(cycles), 1)
        alpha_mid = 0.5 * (record.alpha + np.roll(record.alpha, -1))
        rate_mid = 0.5 * (rate + np.roll(rate, -1))
        return (np.tile(alpha_mid, repeat), np.tile(rate_mid, repeat), np.tile(h, repeat),
                slice((repeat - 1) * n, repeat * n))
    h = np.append(np.diff(record.time), 0.0)
    alpha_mid = np.append(0.5 * (record.alpha[1:] + record.alpha[:-1]), record.alpha[-1])
    rate_mid = np.append(0.5 * (rate[1:] + rate[:-1]), rate[-1])
    return alpha_mid, rate_mid, h, slice(0, n)


#: A score's rollout of a periodic record runs until the start-up transient of p is below this.
SCORE_PERIODIC_TOLERANCE = 1e-6


def scoring_cycles(record: TimeHistory, params: AerofoilParameters, cycles: int = 4,
                   tolerance: float = SCORE_PERIODIC_TOLERANCE) -> int:
    """Repetitions of ``record`` for its score: at least ``cycles`` and, for a periodic record,
    enough that the start-up transient of p (decaying as exp(-T / tau1) per cycle, tau1 = t1 b / U,
    T = 1 / f) is below ``tolerance`` in the last one: 1 + ceil(ln(1 / tolerance) tau1 / T).  The fit
    itself keeps ``cycles`` (its cost is the one the shipped delays minimise)."""
    if not record.periodic:
        return cycles
    tau1, tau2 = time_constants(record.airspeed, record.semichord, params)
    tau = max(tau1, tau2) if uses_angle_lag(params) else tau1  # the lag drive: alpha_d's transient too
    return max(int(cycles), 1 + math.ceil(math.log(1.0 / tolerance) * tau * record.frequency_hz))


def rollout_record(record: TimeHistory, model: SectionModel, params: AerofoilParameters, cycles: int = 4):
    """(p, C) at each sample of ``record``, numeric or symbolic in ``params``."""
    alpha, rate, h, scored = _steps(record, cycles)
    symbolic = has_symbolic_entries(params)
    if symbolic:  # the model dispatches on alpha: CasADi operations need CasADi inputs
        alpha, rate = [ca.DM(v) for v in alpha], [ca.DM(v) for v in rate]
    lagged_angle = record.alpha[0] if not symbolic else ca.DM(record.alpha[0])
    p = p0(lagged_angle, params)
    history = []
    lagged = uses_angle_lag(params)
    for n in range(len(alpha)):
        history.append(p)
        if lagged:
            p, lagged_angle = lag_drive_update(p, lagged_angle, alpha[n], rate[n], record.airspeed, record.semichord, h[n],
                                          params)
        else:
            p = p_update(p, alpha[n], rate[n], record.airspeed, record.semichord, h[n], params)
    ps = history[scored]
    added = noncirculatory_target(record, model)  # zeros without added mass
    if symbolic:
        ps = ca.vertcat(*ps)
        predicted = model.coefficient(ca.DM(record.alpha), ps, params)
        return ps, predicted + ca.DM(added) if model.added_mass else predicted
    ps = np.array([float(v) for v in ps])
    return ps, np.asarray(model.coefficient(record.alpha, ps, params), dtype=float) + added


def quasistatic_prediction(record: TimeHistory, model: SectionModel) -> np.ndarray:
    """The target coefficient of the quasistatic model, p = p0(alpha)."""
    params = model.parameters
    return np.asarray(model.coefficient(record.alpha, np.asarray(p0(record.alpha, params)), params), dtype=float)


# ----------------------------------------------------------------------------------------
# re-identification of the section from a quasi-steady record
# ----------------------------------------------------------------------------------------
def record_coverage_deg(records) -> tuple[float, float]:
    """(lowest, highest) alpha in degrees over ``records``: the range a section fitted to them covers."""
    alpha_deg = np.degrees(np.concatenate([np.asarray(r.alpha, dtype=float) for r in records]))
    return round(float(np.min(alpha_deg)), 9), round(float(np.max(alpha_deg)), 9)


def fit_section_to_record(record: TimeHistory, target: str = "normal", base: AerofoilParameters | None = None,
                          verbose: bool = False, max_iter: int = 200, added_mass: bool = False) -> SectionModel:
    """Quasistatic fit of C = p0 (E a + F) + (1 - p0) A sin(|a| + D), w_plus free, by IPOPT
    (``added_mass``: to the record less its non-circulatory part, and the model carries it)."""
    base = base or thin_symmetric_section()
    alpha = record.alpha
    values = measured_target(record, target) - noncirculatory_target(
        record, SectionModel(base, target, added_mass=added_mass))
    low = np.degrees(alpha) <= 10.0
    high = np.degrees(alpha) >= 20.0
    E0, F0 = np.polyfit(alpha[low], values[low], 1) if low.sum() >= 2 else (2 * math.pi, 0.0)
    if high.sum() >= 2:
        basis = np.column_stack([np.sin(np.abs(alpha[high])), np.cos(np.abs(alpha[high]))])
        (a, b), *_ = np.linalg.lstsq(basis, values[high], rcond=None)
    else:
        a, b = 2.0, 0.0
    x = ca.SX.sym("x", len(SHAPE_BOUNDS))  # A, D, E, F, w_plus
    params = _with_shape(SectionModel(base, target, direct=True), ca.vertsplit(x))
    model = SectionModel(params, target, direct=True)
    residual = model.coefficient(ca.DM(alpha), p0(ca.DM(alpha), params), params) - ca.DM(values)
    x0 = [math.hypot(a, b), math.atan2(b, a), E0, F0, 1.0]
    result = solve_nlp("section_fit", {"x": x, "f": ca.sumsqr(residual)}, x0,
                       lbx=[low for low, _ in SHAPE_BOUNDS], ubx=[high for _, high in SHAPE_BOUNDS],
                       options=ipopt_options(verbose=verbose, max_iter=max_iter))
    if not result.success:
        raise RuntimeError(f"{record.source}: section re-identification failed: IPOPT returned {result.status} "
                           f"after {result.iterations} iterations")
    A, D, E, F, w_plus = (float(v) for v in result.x)
    lift = CoefficientShape(A, 1.0, 0.0, D, E, F, 0.0, 0.0)
    return SectionModel(base.replace(lift=lift, w_plus=w_plus, name=f"{target}-force section",
                                     valid_alpha_deg=record_coverage_deg([record]),
                                     description=f"{target} force re-identified from {record.source}"),
                        target, direct=True, description=f"re-identified from {record.name}", added_mass=added_mass)


# ----------------------------------------------------------------------------------------
# fit of t1, t2
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RecordScore:
    """RMS error of the GK fit and of the quasistatic model on one record."""

    name: str
    source: str
    role: str  # "fit" or "validation"
    reduced_frequency: float | None
    rms_gk: float
    rms_quasistatic: float
    max_error_gk: float

    @property
    def improvement(self) -> float:
        """1 - rms_gk / rms_quasistatic (0.3 = 30% smaller error)."""
        return 1.0 - self.rms_gk / self.rms_quasistatic if self.rms_quasistatic > 0 else 0.0


@dataclass(frozen=True)
class TransientFit:
    """Result of :func:`fit_delays`: t1, t2 with approximate 95% intervals and scores."""

    t1: float
    t2: float
    t1_interval: tuple[float, float]
    t2_interval: tuple[float, float]
    covariance: np.ndarray
    model: SectionModel
    scores: tuple[RecordScore, ...]
    success: bool
    status: str
    iterations: int
    message: str
    residual_std: float
    cycles: int = 4
    quasi_steady_record: str | None = None
    quasistatic_model: SectionModel | None = None

    @property
    def parameters(self) -> AerofoilParameters:
        """The section model with the fitted delays (``added_mass`` as they were fitted)."""
        return self.model.parameters.replace(t1=self.t1, t2=self.t2, added_mass=self.model.added_mass)

    def record_cycles(self, record: TimeHistory) -> int:
        """Repetitions of ``record`` its score was rolled out over (:func:`scoring_cycles`)."""
        return scoring_cycles(record, self.parameters, self.cycles)

    def summary(self) -> dict:
        return {"t1": self.t1, "t2": self.t2, "t1_interval_95": list(self.t1_interval),
                "t2_interval_95": list(self.t2_interval), "covariance": self.covariance,
                "success": self.success, "status": self.status, "iterations": self.iterations,
                "message": self.message, "residual_std": self.residual_std, "target": self.model.target,
                "section": self.model.description or "given aerofoil", "added_mass": self.model.added_mass,
                "gk_drive": self.model.parameters.gk_drive,
                "quasi_steady_record": self.quasi_steady_record,
                "rms": {s.name: s.rms_gk for s in self.scores},
                "rms_quasistatic": {s.name: s.rms_quasistatic for s in self.scores},
                "records": [{"name": s.name, "source": s.source, "role": s.role, "k": s.reduced_frequency,
                             "rms_gk": s.rms_gk, "rms_quasistatic": s.rms_quasistatic,
                             "improvement": s.improvement, "max_error_gk": s.max_error_gk} for s in self.scores]}


def score_record(record: TimeHistory, model: SectionModel, t1: float, t2: float, role: str,
                 cycles: int = 4, quasistatic_model: SectionModel | None = None) -> RecordScore:
    measured = measured_target(record, model.target)
    _, gk = rollout_record(record, model, model.parameters.replace(t1=t1, t2=t2), cycles)
    quasistatic = quasistatic_prediction(record, quasistatic_model or model)
    return RecordScore(record.name, record.source, role, record.reduced_frequency,
                       float(np.sqrt(np.mean((gk - measured) ** 2))),
                       float(np.sqrt(np.mean((quasistatic - measured) ** 2))), float(np.max(np.abs(gk - measured))))


def _shape_vector(model: SectionModel) -> list[float]:
    shape = model.parameters.lift
    return [shape.A, shape.D, shape.E, shape.F, model.parameters.w_plus]


def _with_shape(model: SectionModel, values) -> AerofoilParameters:
    A, D, E, F, w_plus = values
    return model.parameters.replace(lift=CoefficientShape(A, 1.0, 0.0, D, E, F, 0.0, 0.0), w_plus=w_plus)




#: A fitted value this close to a bound (relative to the bound's range) sits at it.
AT_BOUND_TOLERANCE = 1e-6


def not_identified(values: dict, half_widths: dict, bounds: dict) -> list[str]:
    """Why fitted parameters are not identified: a value at a bound (the optimum lies outside),
    or a 95 % interval half-width larger than the value (the data do not fix even its size)."""
    reasons = []
    for name, value in values.items():
        low, high = bounds[name]
        margin = AT_BOUND_TOLERANCE * max(high - low, 1.0)
        for bound, side in ((low, "lower"), (high, "upper")):
            if abs(value - bound) <= margin:
                reasons.append(f"{name} = {value:.4g} sits at its {side} bound {bound:g}")
        half = half_widths[name]
        if not math.isfinite(half) or half > abs(value):
            reasons.append(f"{name} = {value:.4g} +- {half:.4g} (95 %): the interval is wider than the value")
    return reasons


def fit_delays(records, model: SectionModel, *, validation=(), initial=(1.0, 3.0), cycles: int = 4,
               bounds=None, joint: bool = False,
               quasistatic_model: SectionModel | None = None, verbose: bool = False, max_iter: int = 200,
               quasi_steady_record: str | None = None) -> TransientFit:
    """Fit t1, t2 to ``records`` (validation records are only scored).

    ``joint``: also refit the re-identified section shape (A, D, E, F, w_plus of a direct
    model) together with the delays.  Scores compare with ``quasistatic_model`` (default: the
    section before this fit), p = p0(alpha).  ``bounds`` of (t1, t2): default :func:`delay_bounds`.
    """
    bounds = delay_bounds(model.parameters) if bounds is None else bounds
    records = list(records)
    if not records:
        raise ValueError("fit_delays needs at least one record")
    if joint and not model.direct:
        raise ValueError("joint=True refits a re-identified (direct) section; a given aerofoil is kept fixed")
    quasistatic_model = quasistatic_model or model
    n_free = DELAY_COUNT + (len(SHAPE_BOUNDS) if joint else 0)
    x = ca.SX.sym("x", n_free)
    (t1_sym, t2_sym), shape_sym = ca.vertsplit(x[DELAYS]), ca.vertsplit(x[SHAPE])
    params = (_with_shape(model, shape_sym) if joint else model.parameters).replace(t1=t1_sym, t2=t2_sym)
    residuals = []
    for record in records:
        _, predicted = rollout_record(record, model, params, cycles)
        residuals.append(predicted - ca.DM(measured_target(record, model.target)))
    residual = ca.vertcat(*residuals)
    all_bounds = list(bounds) + (list(SHAPE_BOUNDS) if joint else [])
    lower, upper = [b[0] for b in all_bounds], [b[1] for b in all_bounds]
    x0 = list(initial) + (_shape_vector(model) if joint else [])
    result = solve_nlp("delay_fit", {"x": x, "f": ca.sumsqr(residual)}, np.clip(x0, lower, upper),
                       lbx=lower, ubx=upper, options=ipopt_options(verbose=verbose, max_iter=max_iter))
    status, iterations, success = result.status, result.iterations, result.success
    # IPOPT may return a bound relaxed by its bound_relax_factor (t2 = -1e-8 at t2 >= 0 was
    # seen), which AerofoilParameters rejects: the solution lies on the bound, so clip to it
    x_opt = np.clip(result.x, lower, upper)
    t1, t2 = (float(v) for v in x_opt[DELAYS])
    fitted = model if not joint else SectionModel(
        _with_shape(model, [float(v) for v in x_opt[SHAPE]]).replace(valid_alpha_deg=record_coverage_deg(records)),
        model.target, True,
        (model.description + "; shape refitted jointly with t1, t2").strip("; "), model.added_mass)
    jacobian = ca.Function("jacobian", [x], [residual, ca.jacobian(residual, x)])
    r, J = (np.array(v) for v in jacobian(x_opt))
    m = r.size
    variance = float(r.ravel() @ r.ravel()) / max(m - n_free, 1)
    try:
        covariance = variance * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        covariance = np.full((n_free, n_free), np.nan)
    half = 1.96 * np.sqrt(np.abs(np.diag(covariance)))
    message = ("IPOPT: " + status if success else
               f"delay fit failed: IPOPT returned {status} after {iterations} iterations; t1, t2 are not a converged fit")
    unidentified = not_identified({"t1": t1, "t2": t2}, dict(zip(("t1", "t2"), half[DELAYS])), dict(zip(("t1", "t2"),
                                                                                                        bounds)))
    if success and unidentified:
        success = False
        message = f"t1, t2 not identified: {'; '.join(unidentified)} (IPOPT: {status}); the data do not determine them"
    delays = fitted.parameters.replace(t1=t1, t2=t2)
    scores = tuple([score_record(rec, fitted, t1, t2, "fit", scoring_cycles(rec, delays, cycles), quasistatic_model)
                    for rec in records]
                   + [score_record(rec, fitted, t1, t2, "validation", scoring_cycles(rec, delays, cycles),
                                   quasistatic_model) for rec in validation])
    half_t1, half_t2 = half[DELAYS]
    return TransientFit(t1, t2, (t1 - half_t1, t1 + half_t1), (t2 - half_t2, t2 + half_t2), covariance, fitted,
                        scores, success, status, iterations, message, math.sqrt(variance), cycles,
                        quasi_steady_record, quasistatic_model)


def identify_delays(records, *, validation=(), aerofoil: AerofoilParameters | None = None, target: str = "normal",
                    quasi_steady: TimeHistory | None = None, joint: bool = True, verbose: bool = False,
                    added_mass: bool = False, gk_drive: str | None = None, **options) -> TransientFit:
    """t1, t2 with the section given (``aerofoil``, kept fixed) or re-identified: first
    quasistatically from the quasi-steady record (default: the record of lowest reduced
    frequency; this is also the quasistatic baseline of the scores), then, with ``joint``,
    refitted together with t1, t2 on all fit records.  ``added_mass``: the model adds the
    non-circulatory load of each record's motion (:class:`SectionModel`); ``gk_drive`` (None: the
    aerofoil's, "taylor" for a re-identified section) the lag's drive."""
    records = list(records)
    if gk_drive is not None and aerofoil is not None:
        aerofoil = aerofoil.replace(gk_drive=gk_drive)
    if aerofoil is not None:
        model = SectionModel(aerofoil, target, direct=False, description=f"given aerofoil {aerofoil.name}",
                             added_mass=added_mass)
        source = None
    else:
        if quasi_steady is None:
            quasi_steady = min(records, key=lambda r: r.reduced_frequency if r.reduced_frequency is not None else 1e9)
        base = thin_symmetric_section() if gk_drive is None else thin_symmetric_section().replace(gk_drive=gk_drive)
        model = fit_section_to_record(quasi_steady, target, base=base, verbose=verbose, added_mass=added_mass)
        source = quasi_steady.name
    return fit_delays(records, model, validation=validation, verbose=verbose, quasi_steady_record=source,
                      joint=joint and aerofoil is None, **options)
