"""Goman-Khrabrov (GK) aerofoil model with leading- and trailing-edge branches.

Every function here is written once and works on numpy arrays (vectorised over the angle of
attack) and on CasADi SX/MX expressions, so identification, rootfinders and IPOPT get exact
derivatives from the same code that the numeric studies evaluate.

Model (Pons and Cirak, Sec. 3.2, with the readings of docs/model.md), for each coefficient
i in {l, d, m} and alpha wrapped to (-pi, pi]:

    C_sep,i = A_i sin(B_i |alpha - C_i| + D_i)                      (split sinusoid)
    C_att,i = E_i alpha + F_i                 for |alpha| <= 90 deg  (leading edge)
            = G_i (alpha -/+ 180 deg) + H_i   for |alpha| >  90 deg  (trailing edge)
    drag_form "profile" (drag only; A, E, F, G, H >= 0, so c_d >= 0 for every p in [0, 1]):
    C_sep,d = A sin^2(B |alpha - C| + D),  C_att,d = F + E sin^2(alpha - C) (leading edge),
                                                     H + G sin^2(alpha - C) (trailing edge)
    C_i     = p C_att,i + (1 - p) C_sep,i                             (p = 1 attached)
    p0      = 0.5 - slope atan_deg(w_plus |alpha|_deg - offset_deg)             |alpha| <= 90
            = 0.5 - slope atan_deg(w_minus (180 - |alpha|_deg) - offset_deg)    |alpha| >  90
    tau1 dp/dt = p0(alpha - tau2 alpha_dot) - p,   tau1 = t1 b / U,  tau2 = t2 b / U
    gk_drive "lag" | "pade" (docs/model.md; :mod:`gkflight.dynamics.angle_lag`): tau1 dp/dt = p0(alpha_d) - p
    with alpha_d a (0, 1) or (1, 1) Pade approximant of alpha(t - tau2) in place of its Taylor expansion

Angles are radians; the constants of p0 keep the seed's degree form.  ``smoothing_deg`` > 0
replaces |x| by x tanh(x / delta), the +-90 deg branch switch by a tanh blend of width
delta and, with ``clip_p0``, the clip of p0 to [0, 1] by a smooth saturation of the sigmoid's
argument (:func:`smooth_clip`, width delta in alpha), so that Newton and IPOPT see derivatives
everywhere; 0 means the exact model (p0 clipped by min/max).
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from .backend import is_symbolic, ops_for

__all__ = ["COEFFICIENT_NAMES", "SHAPE_NAMES", "DRAG_FORMS", "GK_DRIVES", "PROFILE_NONNEGATIVE", "CoefficientShape",
           "AerofoilParameters", "thin_symmetric_section",
           "wrap_angle", "smooth_abs", "smooth_clip", "p0_saturation_argument", "has_symbolic_entries", "p0",
           "separated", "attached", "mixed", "coefficients", "quasistatic_coefficients", "time_constants", "p_target",
           "p_rate", "p_update", "node_inputs", "lag_step", "check_finite_angles", "coefficient_function"]

COEFFICIENT_NAMES = ("lift", "drag", "moment")
SHAPE_NAMES = ("A", "B", "C", "D", "E", "F", "G", "H")
#: Forms of the drag coefficient: "seed" (Eq. 3.3 as for lift and moment) or "profile" (docs/model.md).
DRAG_FORMS = ("seed", "profile")
#: What drives the lag of p: "taylor" p0(alpha - tau2 alpha_dot) (Goman-Khrabrov), or p0(alpha_d) of a
#: lagged angle, "lag" and "pade" (:mod:`gkflight.dynamics.angle_lag`).
GK_DRIVES = ("taylor", "lag", "pade")
#: The letters of a "profile" drag shape that must be >= 0 (amplitudes, floors and sin^2 factors).
PROFILE_NONNEGATIVE = ("A", "E", "F", "G", "H")


def _as_input(value):
    """numpy arrays for numeric input, symbolic input unchanged."""
    return value if is_symbolic(value) else np.asarray(value, dtype=float)


# ----------------------------------------------------------------------------------------
# parameters
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CoefficientShape:
    """Shape coefficients A..H of one aerodynamic coefficient (angles in radians).

    Separated: A sin(B |alpha - C| + D); attached: E alpha + F (leading edge),
    G (alpha -/+ pi) + H (trailing edge).  ``form`` "profile" (set by
    :class:`AerofoilParameters` on its drag when ``drag_form`` is "profile"; None is the seed's form):
    separated A sin^2(B |alpha - C| + D), attached F + E sin^2(alpha - C), H + G sin^2(alpha - C).
    """

    A: float
    B: float
    C: float
    D: float
    E: float
    F: float
    G: float
    H: float
    form: str | None = None

    def __post_init__(self):
        if self.form == "seed":
            object.__setattr__(self, "form", None)  # one spelling of the seed's form, so shapes compare equal
        elif self.form not in (None, "profile"):
            raise ValueError(f"CoefficientShape.form must be None, 'seed' or 'profile', got {self.form!r}")

    def as_tuple(self) -> tuple[float, ...]:
        return tuple(getattr(self, name) for name in SHAPE_NAMES)

    @classmethod
    def from_sequence(cls, values) -> "CoefficientShape":
        values = [float(v) for v in values]
        if len(values) != len(SHAPE_NAMES):
            raise ValueError(f"CoefficientShape needs 8 values A..H, got {len(values)}")
        return cls(*values)


@dataclass(frozen=True)
class AerofoilParameters:
    """Parameters of the GK section model (SI units, angles in radians).

    ``t1``, ``t2`` are the lag and pitch-rate delays in semichord units (tau = t b / U).
    ``p0_slope`` and ``p0_offset_deg`` are the constants of the arctangent sigmoid
    (0.0058 and 16 deg in Reich et al.); ``w_plus``/``w_minus`` its leading/trailing-edge
    widths.  ``clip_p0`` saturates p0 to [0, 1] (min/max at smoothing 0, smoothly otherwise).
    ``min_airspeed`` floors U in the time constants.  ``smoothing_deg`` > 0 smooths |.|, the
    +-90 deg switch and the saturation of p0.
    ``valid_alpha_deg`` = (low, high): the angle range the parameters were identified on
    (the data's coverage); outside it the model extrapolates (docs/identification.md).
    ``drag_form``: "seed" (the drag shape read as for lift and moment) or "profile" (the drag's
    A, E, F, G, H >= 0 in the profile form, docs/model.md); the drag shape is read in this form
    (its ``form`` is set here), lift and moment always in the seed's.
    ``added_mass``: t1, t2 were identified with Theodorsen's non-circulatory loads added to the
    GK coefficients (:mod:`gkflight.dynamics.added_mass`), so the section is meant to be flown with
    them (the pitching studies default to it; the aircraft's surfaces set it in the case file).
    ``gk_drive``: the lag's target p0(alpha - tau2 alpha_dot) ("taylor", the seed's) or p0(alpha_d) of a
    lagged angle ("lag", "pade"; t2 > 0; docs/model.md).
    """

    lift: CoefficientShape
    drag: CoefficientShape
    moment: CoefficientShape
    w_plus: float = 1.0
    w_minus: float = 1.6
    t1: float = 1.0
    t2: float = 3.0
    p0_slope: float = 0.0058
    p0_offset_deg: float = 16.0
    clip_p0: bool = False
    smoothing_deg: float = 0.0
    min_airspeed: float = 0.5
    valid_alpha_deg: tuple = (-180.0, 180.0)
    name: str = "unnamed"
    description: str = ""
    drag_form: str = "seed"
    added_mass: bool = False
    gk_drive: str = "taylor"

    def __post_init__(self):
        # Symbolic (CasADi) entries are allowed so that identification can build the model
        # with decision variables in place of numbers; only numbers are range-checked.
        for key in ("w_plus", "w_minus", "t1", "p0_slope", "min_airspeed"):
            value = getattr(self, key)
            if is_symbolic(value):
                continue
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"AerofoilParameters.{key} must be finite and > 0, got {value!r}")
        for key in ("t2", "smoothing_deg", "p0_offset_deg"):
            value = getattr(self, key)
            if is_symbolic(value):
                continue
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"AerofoilParameters.{key} must be finite and >= 0, got {value!r}")
        for coefficient in COEFFICIENT_NAMES:
            shape = getattr(self, coefficient)
            if not isinstance(shape, CoefficientShape):
                raise ValueError(f"AerofoilParameters.{coefficient} must be a CoefficientShape")
            for letter, value in zip(SHAPE_NAMES, shape.as_tuple()):
                if not is_symbolic(value) and not math.isfinite(value):
                    raise ValueError(f"AerofoilParameters.{coefficient}.{letter} is not finite: {value!r}")
        self._set_shape_forms()
        if not isinstance(self.added_mass, bool):
            raise ValueError(f"AerofoilParameters.added_mass must be true or false, got {self.added_mass!r}")
        if self.gk_drive not in GK_DRIVES:
            raise ValueError(f"AerofoilParameters.gk_drive must be one of {', '.join(map(repr, GK_DRIVES))}, "
                             f"got {self.gk_drive!r}")
        if self.gk_drive != "taylor" and not is_symbolic(self.t2) and not self.t2 > 0:
            raise ValueError(f"AerofoilParameters.t2 must be > 0 with gk_drive {self.gk_drive!r} (the angle's lag time), "
                             f"got {self.t2!r}")

        low, high = self.valid_alpha_deg
        if not (-180.0 <= low < high <= 180.0):
            raise ValueError(f"AerofoilParameters.valid_alpha_deg must be (low, high) with "
                             f"-180 <= low < high <= 180 deg, got {self.valid_alpha_deg!r}")

    def _set_shape_forms(self):
        """Tag the drag shape with ``drag_form`` (lift and moment with the seed's form); in the
        profile form its A, E, F, G, H must be >= 0 (numbers; symbolic entries are the fit's)."""
        if self.drag_form not in DRAG_FORMS:
            raise ValueError(f"AerofoilParameters.drag_form must be one of {', '.join(map(repr, DRAG_FORMS))}, "
                             f"got {self.drag_form!r}")
        forms = {"lift": None, "drag": None if self.drag_form == "seed" else self.drag_form, "moment": None}
        for coefficient, form in forms.items():
            shape = getattr(self, coefficient)
            if shape.form != form:
                object.__setattr__(self, coefficient, dataclasses.replace(shape, form=form))
        if self.drag_form == "profile":
            for letter in PROFILE_NONNEGATIVE:
                value = getattr(self.drag, letter)
                if not is_symbolic(value) and not value >= 0:
                    raise ValueError(f"AerofoilParameters.drag.{letter} must be >= 0 with drag_form 'profile', "
                                     f"got {value!r}")

    def covers(self, alpha) -> np.ndarray:
        """True where the wrapped angle ``alpha`` (rad) lies inside ``valid_alpha_deg``."""
        low, high = np.radians(self.valid_alpha_deg)
        return (np.asarray(alpha) >= low - 1e-12) & (np.asarray(alpha) <= high + 1e-12)

    def shape(self, coefficient: str) -> CoefficientShape:
        if coefficient not in COEFFICIENT_NAMES:
            raise ValueError(f"unknown coefficient {coefficient!r}; expected one of {COEFFICIENT_NAMES}")
        return getattr(self, coefficient)

    def replace(self, **changes) -> "AerofoilParameters":
        return dataclasses.replace(self, **changes)

    # -- JSON ------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        data = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            data[f.name] = (dict(zip(SHAPE_NAMES, value.as_tuple()))
                            if isinstance(value, CoefficientShape) else value)
        data["valid_alpha_deg"] = [float(v) for v in self.valid_alpha_deg]
        data["angle_unit"] = "rad"
        if self.drag_form == "seed":
            del data["drag_form"]  # absent means the seed's form: files of the seed's form stay as they were
        if not self.added_mass:
            del data["added_mass"]  # absent means false: files without added mass stay as they were
        if self.gk_drive == "taylor":
            del data["gk_drive"]  # absent means the seed's drive: files stay as they were
        return data

    @classmethod
    def from_dict(cls, data: dict, source: str = "parameters") -> "AerofoilParameters":
        if not isinstance(data, dict):
            raise ValueError(f"{source}: expected a JSON object of aerofoil parameters")
        data = dict(data)
        unit = data.pop("angle_unit", "rad")
        if unit != "rad":
            raise ValueError(f"{source}: field 'angle_unit' must be 'rad', got {unit!r}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"{source}: unknown field(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        form = data.get("drag_form", "seed")
        if not (isinstance(form, str) and form in DRAG_FORMS):
            raise ValueError(f"{source}: field 'drag_form' must be one of {', '.join(map(repr, DRAG_FORMS))} "
                             f"(absent: 'seed'), got {form!r}")
        for coefficient in COEFFICIENT_NAMES:
            if coefficient not in data:
                raise ValueError(f"{source}: missing field '{coefficient}'")
            shape = data[coefficient]
            if not isinstance(shape, dict):
                raise ValueError(f"{source}: field '{coefficient}' must be an object with keys A..H")
            extra = sorted(set(shape) - set(SHAPE_NAMES))
            missing = [k for k in SHAPE_NAMES if k not in shape]
            if extra or missing:
                raise ValueError(f"{source}: field '{coefficient}' has unknown keys {extra} / missing keys {missing}")
            try:
                data[coefficient] = CoefficientShape(*(float(shape[k]) for k in SHAPE_NAMES))
            except (TypeError, ValueError) as error:
                raise ValueError(f"{source}: field '{coefficient}': {error}") from None
        if "valid_alpha_deg" in data:
            valid = data["valid_alpha_deg"]
            if not (isinstance(valid, (list, tuple)) and len(valid) == 2):
                raise ValueError(f"{source}: field 'valid_alpha_deg' must be [low_deg, high_deg]")
            try:
                data["valid_alpha_deg"] = (float(valid[0]), float(valid[1]))
            except (TypeError, ValueError):
                raise ValueError(f"{source}: field 'valid_alpha_deg' must hold two numbers, got {valid!r}") from None
        try:
            return cls(**data)
        except ValueError as error:
            raise ValueError(f"{source}: {error}") from None

    def save_json(self, path) -> Path:
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), indent=2) + "\n")
        return path

    @classmethod
    def load_json(cls, path) -> "AerofoilParameters":
        path = Path(path)
        try:
            data = json.loads(path.read_text(encoding="utf-8-sig"))  # a UTF-8 byte-order mark is dropped
        except json.JSONDecodeError as error:
            raise ValueError(f"{path}: not valid JSON ({error})") from None
        return cls.from_dict(data, source=str(path))


def thin_symmetric_section() -> AerofoilParameters:
    """Hand-set defaults for a thin symmetric section (flat-plate separated flow).

    Attached: thin-aerofoil slope 2 pi (leading edge), 0.8 x 2 pi in reversed flow, moment
    about c/4 zero (leading edge) and -0.5 c_l (trailing edge, lift at 3/4 chord).
    Separated: flat plate c_n ~ 2 sin(alpha): c_l ~ sin(2 alpha), c_d ~ 1.8 sin|alpha|^1,
    c_m ~ -0.5 sin(alpha) (centre of pressure near mid chord).  Superseded by the identified
    NACA 0012 set in ``cases/aerofoils/`` once identification has been run.
    """
    pi = math.pi
    return AerofoilParameters(
        lift=CoefficientShape(A=1.0, B=2.0, C=pi, D=pi, E=2 * pi, F=0.0, G=0.8 * 2 * pi, H=0.0),
        drag=CoefficientShape(A=1.8, B=1.0, C=0.0, D=0.0, E=0.0, F=0.012, G=0.0, H=0.03),
        moment=CoefficientShape(A=-0.5, B=1.0, C=pi, D=0.0, E=0.0, F=0.0, G=-0.4 * 2 * pi, H=0.0),
        name="thin-symmetric-default",
        description="hand-set flat-plate-like defaults for a thin symmetric section",
    )


# ----------------------------------------------------------------------------------------
# model functions (numpy or CasADi)
# ----------------------------------------------------------------------------------------
def wrap_angle(angle):
    """Wrap an angle (rad) to (-pi, pi]:  a - 2 pi ceil((a - pi) / (2 pi)).

    The same floating-point operations for numpy and CasADi, so both give bit-identical angles
    (-pi maps to +pi in both; atan2(sin a, cos a) would give -pi there, on the other side of
    a non-periodic split sinusoid).  CasADi differentiates ceil as 0: d wrap / d a = 1.
    """
    angle = _as_input(angle)
    op = ops_for(angle)
    return angle - (2.0 * math.pi) * op.ceil((angle - math.pi) / (2.0 * math.pi))


def smooth_abs(x, delta, op):
    """|x|, or x tanh(x / delta) when delta > 0: C-infinity, >= 0, within 0.28 delta of |x| and
    equal to it to round-off beyond 20 delta (1 - tanh 20 = 8e-18), so an odd coefficient written
    with the kink at +-180 deg (a symmetric section) stays exactly odd; sqrt(x^2 + delta^2) differs
    by delta^2 / 2|x| everywhere, which gave the symmetric fin c_l(0) = -8e-8 and no trim."""
    return x * op.tanh(x / delta) if delta > 0 else op.fabs(x)


def _trailing_edge_weight(abs_alpha, delta, op):
    """1 for |alpha| > 90 deg, 0 below; a tanh blend of width delta when delta > 0."""
    if delta > 0:
        return 0.5 * (1.0 + op.tanh((abs_alpha - math.pi / 2) / delta))
    return op.indicator(abs_alpha > math.pi / 2)


def _atan_deg(x, op):
    return op.atan(x) * (180.0 / math.pi)


def smooth_clip(x, low, high, width, op):
    """clip(x, low, high) = (low + high)/2 + (|x - low| - |x - high|)/2, with every |.| replaced by
    sqrt(.^2 + width^2): a difference of two algebraic softplus functions
    s(z) = (z + sqrt(z^2 + width^2))/2,

        smooth_clip = low + s(x - low) - s(x - high).

    C-infinity for width > 0, and strictly inside (low, high) for every x: z -> sqrt(z^2 + w^2) is
    1-Lipschitz with slope < 1, so the two roots differ by less than high - low (in floating point
    too for widths >= 1e-3 and |x| <= 2000, tested; 1e-4 leaves the bounds by 1e-13).  It differs from
    the clip by at most width/2 (at x = low, high) and tends to it as width -> 0.  No exponentials,
    so no overflow for small widths, and CasADi's derivatives are exact at every point (no branch).
    (Not :func:`smooth_abs`: x tanh(x/w) has slopes up to 1.2, so its difference would overshoot.)
    ``width`` may be a CasADi expression (a fitted sigmoid width times the smoothing)."""
    lower = op.sqrt((x - low) * (x - low) + width * width)
    upper = op.sqrt((x - high) * (x - high) + width * width)
    return 0.5 * (low + high) + 0.5 * (lower - upper)


def p0_saturation_argument(p0_slope: float) -> float:
    """x1 > 0 with 0.5 - s atan_deg(x1) >= 0 and 0.5 - s atan_deg(-x1) <= 1 in floating point,
    x1 = tan(0.5 / s deg) up to rounding (15.06 for s = 0.0058): the sigmoid's argument where p0
    reaches 0 (and -x1 where it reaches 1); ``inf`` when s <= 1/180 (p0 never leaves [0, 1])."""
    s = float(p0_slope)
    if 0.5 / s >= 90.0:
        return math.inf
    bound = math.tan(math.radians(0.5 / s))
    while 0.5 - s * math.degrees(math.atan(bound)) < 0.0 or 0.5 - s * math.degrees(math.atan(-bound)) > 1.0:
        bound = math.nextafter(bound, 0.0)
    return bound


def has_symbolic_entries(params: AerofoilParameters) -> bool:
    """True if any model parameter is a CasADi expression (identification builds them so)."""
    return is_symbolic(params.w_plus, params.w_minus, params.t1, params.t2) or any(
        is_symbolic(*params.shape(name).as_tuple()) for name in COEFFICIENT_NAMES)


class _Angle:
    """Quantities of one angle of attack shared by p0 and all coefficient branches."""

    def __init__(self, alpha, params: AerofoilParameters):
        if not is_symbolic(alpha):
            check_finite_angles(alpha)
            if has_symbolic_entries(params):
                alpha = ca.DM(alpha)  # symbolic parameters: build CasADi expressions throughout
        self.alpha = wrap_angle(alpha)
        self.op = ops_for(self.alpha)
        self.delta = math.radians(params.smoothing_deg)
        self.abs_alpha = smooth_abs(self.alpha, self.delta, self.op)
        self.trailing_weight = _trailing_edge_weight(self.abs_alpha, self.delta, self.op)
        # alpha -/+ pi: distance from reversed flow, on the side alpha is on
        self.reversed_offset = self.alpha - math.pi * self.op.sign_nonnegative(self.alpha)
        # |alpha -/+ pi| = 180 deg - |alpha|, smoothed like |alpha| (smooth across the wrap at +-180 deg)
        self.reversed_distance = (math.pi - self.abs_alpha if self.delta == 0
                                  else smooth_abs(self.reversed_offset, self.delta, self.op))


def _p0(angle: _Angle, params: AerofoilParameters):
    """p0 = 0.5 - s atan_deg(x) per edge, x the sigmoid's argument (docs/model.md): x = w_plus |alpha|
    - a0 (leading edge), w_minus |alpha -/+ 180| - a0 (trailing edge), both distances smoothed
    (:func:`smooth_abs`), so the trailing-edge p0 is smooth across the wrap at +-180 deg.

    ``clip_p0`` saturates p0 to [0, 1]: exactly (min/max of the value) for smoothing 0; for
    smoothing delta > 0 smoothly, by :func:`smooth_clip` of the argument x to [-x1, x1] (the x
    where p0 = 1, 0) over the width w delta (delta of alpha: x moves by w per degree), so p0 stays
    inside [0, 1] and is C-infinity in alpha and in the widths."""
    op = angle.op
    leading_x = params.w_plus * (angle.abs_alpha * (180.0 / math.pi)) - params.p0_offset_deg
    trailing_x = params.w_minus * (angle.reversed_distance * (180.0 / math.pi)) - params.p0_offset_deg
    smooth_saturation = params.clip_p0 and angle.delta > 0
    if smooth_saturation:
        bound = p0_saturation_argument(params.p0_slope)
        if math.isfinite(bound):
            width_deg = math.degrees(angle.delta)
            leading_x = smooth_clip(leading_x, -bound, bound, params.w_plus * width_deg, op)
            trailing_x = smooth_clip(trailing_x, -bound, bound, params.w_minus * width_deg, op)
    leading = 0.5 - params.p0_slope * _atan_deg(leading_x, op)
    trailing = 0.5 - params.p0_slope * _atan_deg(trailing_x, op)
    value = leading + angle.trailing_weight * (trailing - leading)
    if params.clip_p0 and not smooth_saturation:
        value = op.fmin(op.fmax(value, 0.0), 1.0)
    return value


def _separated(angle: _Angle, shape: CoefficientShape):
    """A sin(B |alpha - C| + D), or A sin^2(B |alpha - C| + D) >= 0 in the profile form."""
    sine = angle.op.sin(shape.B * smooth_abs(angle.alpha - shape.C, angle.delta, angle.op) + shape.D)
    return shape.A * (sine * sine if shape.form == "profile" else sine)


def _attached(angle: _Angle, shape: CoefficientShape):
    """E alpha + F | G (alpha -/+ pi) + H, or in the profile form F + E sin^2(alpha - C) | H + G sin^2(alpha - C)
    (sin^2 has period pi, so both edges are even about C and C + pi); a blend of two values >= 0 with a
    weight in [0, 1] (exact or tanh), so >= 0 across the switch too."""
    if shape.form == "profile":
        sine = angle.op.sin(angle.alpha - shape.C)
        leading = shape.F + shape.E * (sine * sine)
        trailing = shape.H + shape.G * (sine * sine)
    else:
        leading = shape.E * angle.alpha + shape.F
        trailing = shape.G * angle.reversed_offset + shape.H
    return leading + angle.trailing_weight * (trailing - leading)


def p0(alpha, params: AerofoilParameters):
    """Quasistatic mixing p0(alpha): arctangent sigmoid, leading and trailing edge."""
    return _p0(_Angle(_as_input(alpha), params), params)


def separated(alpha, shape: CoefficientShape, params: AerofoilParameters):
    """Separated-flow split sinusoid A sin(B |alpha - C| + D)."""
    return _separated(_Angle(_as_input(alpha), params), shape)


def attached(alpha, shape: CoefficientShape, params: AerofoilParameters):
    """Attached-flow linear branches: leading edge for |alpha| <= 90 deg, trailing edge beyond."""
    return _attached(_Angle(_as_input(alpha), params), shape)


def _mixed(angle: _Angle, p, shape: CoefficientShape):
    separated_value = _separated(angle, shape)
    return separated_value + p * (_attached(angle, shape) - separated_value)


def mixed(alpha, p, shape: CoefficientShape, params: AerofoilParameters):
    """C = p C_att + (1 - p) C_sep (p = 1 attached)."""
    return _mixed(_Angle(_as_input(alpha), params), _as_input(p), shape)


def coefficients(alpha, p, params: AerofoilParameters):
    """(c_l, c_d, c_m) at angle of attack ``alpha`` (rad) and separation state ``p``."""
    angle = _Angle(_as_input(alpha), params)
    p = _as_input(p)
    return tuple(_mixed(angle, p, params.shape(name)) for name in COEFFICIENT_NAMES)


def quasistatic_coefficients(alpha, params: AerofoilParameters):
    """(c_l, c_d, c_m) of the quasistatic model, p = p0(alpha)."""
    angle = _Angle(_as_input(alpha), params)
    p = _p0(angle, params)
    return tuple(_mixed(angle, p, params.shape(name)) for name in COEFFICIENT_NAMES)


def time_constants(airspeed, semichord, params: AerofoilParameters):
    """(tau1, tau2) = (t1, t2) b / max(U, U_min), in seconds.

    U is an airspeed magnitude (>= 0; the floor U_min = ``min_airspeed`` keeps tau finite as
    U -> 0) and b the semichord (> 0); numeric values outside that range raise ValueError.
    """
    airspeed = _as_input(airspeed)
    if not is_symbolic(airspeed) and not np.all(np.isfinite(airspeed) & (airspeed >= 0)):
        raise ValueError(f"airspeed must be finite and >= 0 (a magnitude), got {airspeed!r}")
    if not is_symbolic(semichord) and not np.all(np.isfinite(semichord) & (np.asarray(semichord) > 0)):
        raise ValueError(f"semichord must be finite and > 0, got {semichord!r}")
    op = ops_for(airspeed)
    speed = op.fmax(airspeed, params.min_airspeed)
    return params.t1 * semichord / speed, params.t2 * semichord / speed


def _lag_target(alpha, alpha_rate, tau2, params: AerofoilParameters):
    return p0(_as_input(alpha) - tau2 * _as_input(alpha_rate), params)


def p_target(alpha, alpha_rate, airspeed, semichord, params: AerofoilParameters):
    """The lag's target p0(alpha - tau2 alpha_dot)."""
    _, tau2 = time_constants(airspeed, semichord, params)
    return _lag_target(alpha, alpha_rate, tau2, params)


def p_rate(p, alpha, alpha_rate, airspeed, semichord, params: AerofoilParameters):
    """dp/dt = (p0(alpha - tau2 alpha_dot) - p) / tau1 (GK lag, continuous form)."""
    tau1, tau2 = time_constants(airspeed, semichord, params)
    return (_lag_target(alpha, alpha_rate, tau2, params) - p) / tau1


def p_update(p, alpha, alpha_rate, airspeed, semichord, step, params: AerofoilParameters):
    """Exact exponential update over ``step`` seconds for frozen inputs.

    p_next = p0 + (p - p0) exp(-h / tau1); stable for any step.
    """
    p = _as_input(p)
    tau1, tau2 = time_constants(airspeed, semichord, params)  # once: the update is the hot path
    target = _lag_target(alpha, alpha_rate, tau2, params)
    op = ops_for(p, target)
    return target + (p - target) * op.exp(-step / tau1)


def node_inputs(alpha_before, alpha_after, airspeed_before, airspeed_after, step):
    """Lag inputs at the node between two samples a step apart (the midpoint rule's inputs):

        alpha = alpha_a + wrap(alpha_b - alpha_a) / 2,   alpha_dot = wrap(alpha_b - alpha_a) / h,
        U = (U_a + U_b) / 2,

    each second-order accurate at the node for smooth histories (the wrap keeps a pass through
    +-180 deg a small step; p0 wraps alpha itself).
    """
    increment = wrap_angle(_as_input(alpha_after) - _as_input(alpha_before))
    return (_as_input(alpha_before) + 0.5 * increment, increment / step,
            0.5 * (_as_input(airspeed_before) + _as_input(airspeed_after)))


def lag_step(p, alpha_before, alpha_after, airspeed_before, airspeed_after, semichord, step,
             params: AerofoilParameters):
    """The discrete GK lag, written once: p across one step of length h whose inputs are sampled
    at its two ends, i.e. the exponential midpoint rule

        p_next = p_update(p, alpha_mid, alpha_dot_mid, U_mid, h)   (inputs from :func:`node_inputs`).

    The aircraft applies it on the dual grid (p_{k-1/2} -> p_{k+1/2} from the half-step alpha,
    U of the intervals either side of t_k), second order in h (docs/model.md, "Discretisation
    of the lag").
    """
    alpha, alpha_rate, airspeed = node_inputs(alpha_before, alpha_after, airspeed_before, airspeed_after, step)
    return p_update(p, alpha, alpha_rate, airspeed, semichord, step, params)


def check_finite_angles(alpha, name: str = "alpha") -> np.ndarray:
    """Raise ValueError naming ``name`` if any angle is not finite."""
    alpha = np.asarray(alpha, dtype=float)
    bad = ~np.isfinite(alpha)
    if bad.any():
        index = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name} must be finite; entry {index} is {alpha.flat[index]!r}")
    return alpha


# ----------------------------------------------------------------------------------------
# CasADi Functions
# ----------------------------------------------------------------------------------------
def coefficient_function(params: AerofoilParameters, quasistatic: bool = False) -> ca.Function:
    """casadi.Function (alpha, p) -> (cl, cd, cm), or alpha -> (cl, cd, cm) if quasistatic."""
    alpha = ca.SX.sym("alpha")
    if quasistatic:
        cl, cd, cm = quasistatic_coefficients(alpha, params)
        return ca.Function("gk_quasistatic", [alpha], [cl, cd, cm], ["alpha"], ["cl", "cd", "cm"])
    p = ca.SX.sym("p")
    cl, cd, cm = coefficients(alpha, p, params)
    return ca.Function("gk_coefficients", [alpha, p], [cl, cd, cm], ["alpha", "p"], ["cl", "cd", "cm"])
