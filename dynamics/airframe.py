"""Aircraft case file: frozen dataclasses and a strict TOML loader.

A case file (``cases/aircraft/*.toml``, read with Python's ``tomllib``) describes one
airframe: mass properties of the fuselage and the two wings, the wing hinge points and
joint limits, the wing planform and strips, the horizontal and vertical tail with
elevator and rudder, the propeller, fuselage drag, air density and gravity.  Every
field is required but a few options (the flap and throttle rate limits: absent, unlimited),
unknown fields are rejected and every number is range-checked; the error names the file and
the dotted field (``wing.strips``).

Frames and units (docs/integrator.md, "Conventions"): body frame FRD with origin at the
fuselage reference point O, SI units, angles in degrees only in fields ending in ``_deg``.
The right wing is given; the left wing is its mirror image in the body x-z plane.  The
shipped case files live in ``gkflight.cases`` (``gkflight.cases.paths.DEFAULT_AIRCRAFT``);
this module has no default file.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .aerofoil import AerofoilParameters

__all__ = ["JOINT_NAMES", "RATE_LIMIT_FIELDS", "INDUCED_MODES", "CIRCULATION_LAG", "MassProperties", "JointLimits", "WingConfig", "TailSurfaceConfig", "PropellerConfig",
           "FuselageConfig", "EnvironmentConfig", "AircraftConfig", "load_aircraft"]

JOINT_NAMES = ("sweep", "dihedral", "incidence")
#: the optional rate limit of the throttle and of each flap: (table, field) in a case file
RATE_LIMIT_FIELDS = {"throttle": ("propeller", "throttle_rate_per_s"), "elevator": ("horizontal_tail", "flap_rate_deg_s"),
                     "rudder": ("vertical_tail", "flap_rate_deg_s")}
#: ``induced`` of a case file: strip theory alone, a lifting line over the strips (circulations solved
#: in the step), or the unsteady lifting line (circulations carried in the state and relaxed in time)
INDUCED_MODES = ("none", "lifting-line", "unsteady-lifting-line")
#: default ``circulation_lag`` (semichords of travel): the faster exponent of Jones's approximation of
#: Wagner's function, 1 - 0.165 exp(-0.0455 s) - 0.335 exp(-0.3 s), 1 / 0.3 (docs/aero_extensions.md)
CIRCULATION_LAG = 1.0 / 0.3


# ----------------------------------------------------------------------------------------
# field specifications
# ----------------------------------------------------------------------------------------
def _spec(kind, low=None, high=None, low_open=False, doc=""):
    """Field metadata: kind in {float, int, str, vec3, pair, inertia}; range [low, high]."""
    return field(metadata={"kind": kind, "low": low, "high": high, "low_open": low_open, "doc": doc})


def _option(kind, default, choices=None, doc=""):
    """An optional field (kind "bool" or "str"; ``choices`` for "str"): absent means ``default``, so
    case files written before the option existed keep their meaning."""
    return field(default=default, metadata={"kind": kind, "low": None, "high": None, "low_open": False,
                                            "default": default, "choices": choices, "doc": doc})


def _optional_rate(doc=""):
    """An optional positive rate limit: absent means unlimited (``math.inf``), so case files written
    before the field existed keep their meaning; given, it must be a finite number > 0."""
    return field(default=math.inf, metadata={"kind": "float", "low": 0.0, "high": None, "low_open": True,
                                             "default": math.inf, "doc": doc})


def _fail(source, where, message):
    raise ValueError(f"{source}: field '{where}' {message}")


def _number(value, source, where):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        _fail(source, where, f"must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        _fail(source, where, f"must be finite, got {value!r}")
    return value


def _check_range(value, meta, source, where):
    low, high = meta["low"], meta["high"]
    if low is not None and (value < low or (meta["low_open"] and value == low)):
        _fail(source, where, f"= {value!r} is out of range (must be {'>' if meta['low_open'] else '>='} {low})")
    if high is not None and value > high:
        _fail(source, where, f"= {value!r} is out of range (must be <= {high})")


def _convert(value, meta, source, where):
    kind = meta["kind"]
    if kind == "bool":
        if not isinstance(value, bool):
            _fail(source, where, f"must be true or false, got {value!r}")
        return value
    if kind == "str":
        if not isinstance(value, str):
            _fail(source, where, f"must be a string, got {value!r}")
        choices = meta.get("choices")
        if choices is not None and value not in choices:
            _fail(source, where, f"= {value!r} is not one of {', '.join(repr(c) for c in choices)}")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            _fail(source, where, f"must be an integer, got {value!r}")
        _check_range(value, meta, source, where)
        return value
    if kind == "float":
        value = _number(value, source, where)
        _check_range(value, meta, source, where)
        return value
    sizes = {"vec3": 3, "pair": 2, "inertia": 6}
    if not isinstance(value, list) or len(value) != sizes[kind]:
        _fail(source, where, f"must be a list of {sizes[kind]} numbers, got {value!r}")
    values = tuple(_number(v, f"{source}", f"{where}[{i}]") for i, v in enumerate(value))
    if kind == "pair" and not values[0] < values[1]:
        _fail(source, where, f"must be [lower, upper] with lower < upper, got {list(values)}")
    if kind == "pair":
        for i, v in enumerate(values):
            _check_range(v, meta, source, f"{where}[{i}]")
    if kind == "inertia":
        _check_inertia(values, source, where)
    return values


def _check_inertia(values, source, where):
    """[Ixx, Iyy, Izz, Ixy, Ixz, Iyz] must be a positive definite, physical tensor."""
    ixx, iyy, izz, ixy, ixz, iyz = values
    tensor = np.array([[ixx, -ixy, -ixz], [-ixy, iyy, -iyz], [-ixz, -iyz, izz]])
    eig = np.linalg.eigvalsh(tensor)
    if eig.min() <= 0:
        _fail(source, where, f"is not positive definite (eigenvalues {eig.tolist()})")
    # triangle inequality of principal moments (a physical mass distribution)
    a, b, c = sorted(eig)
    if c > a + b + 1e-12 * c:
        _fail(source, where, f"violates the triangle inequality of principal moments {eig.tolist()}")


def _build(cls, table, source, prefix, extra=None):
    """Build dataclass ``cls`` from a TOML table, rejecting unknown and missing fields."""
    where = prefix or "<top level>"
    if not isinstance(table, dict):
        raise ValueError(f"{source}: field '{where}' must be a table")
    extra = extra or {}
    specs = {f.name: f for f in dataclasses.fields(cls) if "kind" in f.metadata}
    nested = {f.name: f for f in dataclasses.fields(cls) if "table" in f.metadata}
    known = set(specs) | set(nested)
    unknown = sorted(set(table) - known)
    if unknown:
        names = ", ".join(f"'{prefix + '.' if prefix else ''}{name}'" for name in unknown)
        raise ValueError(f"{source}: unknown field(s) {names}; known fields: {', '.join(sorted(known))}")
    values = {}
    for name in list(specs) + list(nested):
        dotted = f"{prefix}.{name}" if prefix else name
        if name not in table and "default" in getattr(specs.get(name), "metadata", {}):
            values[name] = specs[name].metadata["default"]
            continue
        if name not in table:
            raise ValueError(f"{source}: missing field '{dotted}'")
        if name in nested:
            values[name] = _build(nested[name].metadata["table"], table[name], source, dotted)
        else:
            values[name] = _convert(table[name], specs[name].metadata, source, dotted)
    values.update(extra)
    try:
        return cls(**values)
    except ValueError as error:
        raise ValueError(f"{source}: {error}") from None


def _table(cls, doc=""):
    return field(metadata={"table": cls, "doc": doc})


# ----------------------------------------------------------------------------------------
# dataclasses
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MassProperties:
    """Rigid mass: mass (kg), centre of mass (m, component frame), inertia about the centre
    of mass in component axes [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] (kg m^2, products defined
    as Ixy = int x y dm, so the tensor is [[Ixx, -Ixy, -Ixz], ...])."""

    mass_kg: float = _spec("float", 0.0, low_open=True)
    centre_of_mass_m: tuple = _spec("vec3")
    inertia_kg_m2: tuple = _spec("inertia")

    def inertia_tensor(self):
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia_kg_m2
        return np.array([[ixx, -ixy, -ixz], [-ixy, iyy, -iyz], [-ixz, -iyz, izz]])


@dataclass(frozen=True)
class JointLimits:
    """Limits of the three wing joint angles (deg) and their rates (deg/s)."""

    sweep_deg: tuple = _spec("pair", -90.0, 90.0)
    dihedral_deg: tuple = _spec("pair", -90.0, 90.0)
    incidence_deg: tuple = _spec("pair", -180.0, 180.0)
    sweep_rate_deg_s: float = _spec("float", 0.0, low_open=True)
    dihedral_rate_deg_s: float = _spec("float", 0.0, low_open=True)
    incidence_rate_deg_s: float = _spec("float", 0.0, low_open=True)

    def angle_limits_deg(self, joint: str) -> tuple:
        return getattr(self, f"{joint}_deg")

    def rate_limit_deg_s(self, joint: str) -> float:
        return getattr(self, f"{joint}_rate_deg_s")


@dataclass(frozen=True)
class WingConfig:
    """Right wing (the left one is its mirror image).

    Wing frame: origin at the hinge point, axes parallel to the body axes at zero joint
    angles.  The quarter-chord line runs along +y from ``root_offset_m`` to the tip
    ``span_m / 2 - hinge_point_m[1]`` further out, at x = ``quarter_chord_x_m``; chord
    tapers linearly root -> tip.  ``strips`` equal-width strips per wing.
    """

    hinge_point_m: tuple = _spec("vec3")
    span_m: float = _spec("float", 0.0, low_open=True, doc="tip-to-tip span at zero joint angles")
    root_chord_m: float = _spec("float", 0.0, low_open=True)
    tip_chord_m: float = _spec("float", 0.0, low_open=True)
    quarter_chord_x_m: float = _spec("float")
    strips: int = _spec("int", 1, 1000)
    aerofoil_file: str = _spec("str")
    mass: MassProperties = _table(MassProperties)
    limits: JointLimits = _table(JointLimits)
    aerofoil: AerofoilParameters = None
    added_mass: bool = _option("bool", False, doc="Theodorsen's non-circulatory loads on the strips")

    def __post_init__(self):
        if self.hinge_point_m[1] <= 0:
            raise ValueError(f"field 'wing.hinge_point_m[1]' must be > 0 (right wing), got {self.hinge_point_m[1]}")
        if self.span_m / 2 <= self.hinge_point_m[1]:
            raise ValueError("field 'wing.span_m' must exceed twice the hinge offset wing.hinge_point_m[1]")

    @property
    def semispan_m(self) -> float:
        """Length of one wing from hinge to tip."""
        return self.span_m / 2 - self.hinge_point_m[1]


@dataclass(frozen=True)
class TailSurfaceConfig:
    """A tail surface fixed to the fuselage, with a plain flap (elevator or rudder).

    ``root_quarter_chord_m``: quarter chord at the root (centre line, body frame).
    The horizontal tail spans +-span/2 in y; the vertical tail spans ``span_m`` upward
    (-z).  ``incidence_deg``: setting angle (nose up for the horizontal tail, nose to
    starboard for the fin).  Flap model: attached-flow effective-alpha shift
    alpha_eff = alpha + effectiveness * delta (see dynamics/strip.py).  ``flap_rate_deg_s``:
    the flap's rate limit (optional; absent: ``math.inf``, unlimited).
    """

    root_quarter_chord_m: tuple = _spec("vec3")
    span_m: float = _spec("float", 0.0, low_open=True)
    root_chord_m: float = _spec("float", 0.0, low_open=True)
    tip_chord_m: float = _spec("float", 0.0, low_open=True)
    incidence_deg: float = _spec("float", -30.0, 30.0)
    strips: int = _spec("int", 1, 1000)
    aerofoil_file: str = _spec("str")
    flap_chord_fraction: float = _spec("float", 0.0, 1.0, low_open=True)
    flap_effectiveness: float = _spec("float", 0.0, 1.0)
    flap_limit_deg: float = _spec("float", 0.0, 90.0, low_open=True)
    flap_rate_deg_s: float = _optional_rate("flap deflection rate limit (deg/s); absent: unlimited")
    aerofoil: AerofoilParameters = None
    added_mass: bool = _option("bool", False, doc="Theodorsen's non-circulatory loads on the strips")


@dataclass(frozen=True)
class PropellerConfig:
    """Propeller: thrust T = throttle T_max (1 - V_axial / V_zero) along ``axis`` at
    ``position_m`` (V_axial: airspeed component along the axis; V_zero: speed of zero
    thrust, roughly pitch speed).  Throttle in [0, 1], changing at most ``throttle_rate_per_s``
    (optional; absent: ``math.inf``, unlimited); torque and slipstream neglected."""

    position_m: tuple = _spec("vec3")
    axis: tuple = _spec("vec3")
    max_thrust_n: float = _spec("float", 0.0)
    zero_thrust_speed_m_s: float = _spec("float", 0.0, low_open=True)
    throttle_rate_per_s: float = _optional_rate("throttle rate limit (full range per s); absent: unlimited")

    def __post_init__(self):
        norm = math.sqrt(sum(a * a for a in self.axis))
        if abs(norm - 1.0) > 1e-6:
            raise ValueError(f"field 'propeller.axis' must be a unit vector, |axis| = {norm}")


@dataclass(frozen=True)
class FuselageConfig:
    """Fuselage mass and drag.  Drag at ``drag_point_m``: F = 1/2 rho |V| (A_x V_x, A_n V_y,
    A_n V_z) in body axes, V air-relative velocity; A_x axial and A_n cross-flow drag areas
    (C_D times reference area, m^2)."""

    mass: MassProperties = _table(MassProperties)
    drag_point_m: tuple = _spec("vec3")
    axial_drag_area_m2: float = _spec("float", 0.0)
    crossflow_drag_area_m2: float = _spec("float", 0.0)


@dataclass(frozen=True)
class EnvironmentConfig:
    """Air density (kg/m^3) and gravity (m/s^2, along +z inertial)."""

    air_density_kg_m3: float = _spec("float", 0.0, 10.0, low_open=True)
    gravity_m_s2: float = _spec("float", 0.0, 100.0)


@dataclass(frozen=True)
class AircraftConfig:
    """A whole airframe as read from a case file."""

    name: str = _spec("str")
    description: str = _spec("str")
    environment: EnvironmentConfig = _table(EnvironmentConfig)
    fuselage: FuselageConfig = _table(FuselageConfig)
    wing: WingConfig = _table(WingConfig)
    horizontal_tail: TailSurfaceConfig = _table(TailSurfaceConfig)
    vertical_tail: TailSurfaceConfig = _table(TailSurfaceConfig)
    propeller: PropellerConfig = _table(PropellerConfig)
    source: str = ""
    induced: str = _option("str", "none", INDUCED_MODES, doc="finite-wing induced flow (docs/aero_extensions.md)")
    circulation_lag: float = field(default=CIRCULATION_LAG, metadata={
        "kind": "float", "low": 0.0, "high": None, "low_open": True, "default": CIRCULATION_LAG,
        "doc": "the unsteady lifting line's circulation lag tau = circulation_lag b / U (semichords)"})

    @property
    def total_mass_kg(self) -> float:
        return self.fuselage.mass.mass_kg + 2 * self.wing.mass.mass_kg

    @property
    def strip_count(self) -> int:
        return 2 * self.wing.strips + self.horizontal_tail.strips + self.vertical_tail.strips

    def rate_limit(self, control: str) -> float:
        """The rate limit of ``control`` (a key of ``RATE_LIMIT_FIELDS``) in SI: throttle per s,
        flaps rad/s; ``math.inf`` when the case file gives none."""
        if control not in RATE_LIMIT_FIELDS:
            raise ValueError(f"control must be one of {', '.join(RATE_LIMIT_FIELDS)}, got {control!r}")
        table, name = RATE_LIMIT_FIELDS[control]
        value = getattr(getattr(self, table), name)
        return value if control == "throttle" else math.radians(value)

    def replace(self, **changes) -> "AircraftConfig":
        return dataclasses.replace(self, **changes)

    def with_gravity(self, gravity_m_s2: float) -> "AircraftConfig":
        return self.replace(environment=dataclasses.replace(self.environment, gravity_m_s2=float(gravity_m_s2)))

    def with_strips(self, wing: int, horizontal_tail: int, vertical_tail: int) -> "AircraftConfig":
        """Copy with other strip counts (for convergence and benchmark studies); each a whole
        number in 1..1000, as in a case file."""
        for name, value in (("wing", wing), ("horizontal_tail", horizontal_tail), ("vertical_tail", vertical_tail)):
            if isinstance(value, bool) or not float(value).is_integer() or not 1 <= value <= 1000:
                raise ValueError(f"strips of the {name.replace('_', ' ')} must be a whole number in 1..1000, got {value!r}")
        return self.replace(
            wing=dataclasses.replace(self.wing, strips=int(wing)),
            horizontal_tail=dataclasses.replace(self.horizontal_tail, strips=int(horizontal_tail)),
            vertical_tail=dataclasses.replace(self.vertical_tail, strips=int(vertical_tail)),
        )

    def with_aerofoil(self, params: AerofoilParameters) -> "AircraftConfig":
        """Copy with every surface using ``params``."""
        return self.replace(
            wing=dataclasses.replace(self.wing, aerofoil=params),
            horizontal_tail=dataclasses.replace(self.horizontal_tail, aerofoil=params),
            vertical_tail=dataclasses.replace(self.vertical_tail, aerofoil=params),
        )


def _load_aerofoil(case_path: Path, relative: str, where: str) -> AerofoilParameters:
    path = (case_path.parent / relative).resolve()
    if not path.is_file():
        raise ValueError(f"{case_path}: field '{where}' names {relative!r}, which does not exist ({path})")
    return AerofoilParameters.load_json(path)


_AEROFOIL_FIELDS = ("wing", "horizontal_tail", "vertical_tail")


def _merged(base: dict, over: dict) -> dict:
    """``over``'s fields over ``base``'s, table by table (a variant's sub-table replaces only the fields it sets)."""
    out = dict(base)
    for key, value in over.items():
        out[key] = _merged(base[key], value) if isinstance(value, dict) and isinstance(base.get(key), dict) else value
    return out


def _read_case_table(path: Path, chain: tuple) -> dict:
    """The case file's table, with ``base = "OTHER.toml"`` (a variant: OTHER's fields, this file's over
    them) resolved recursively.  Aerofoil files stay relative to the file that names them, so each
    level's are made absolute before merging."""
    if not path.is_file():
        named = f" (the base of {chain[-1]})" if chain else ""
        raise FileNotFoundError(f"aircraft case file {path}{named} does not exist")
    if path.resolve() in chain:
        raise ValueError(f"{path}: field 'base' makes a cycle ({' -> '.join(str(p) for p in chain + (path,))})")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))  # a UTF-8 byte-order mark is dropped
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not valid TOML ({error})") from None
    for part in _AEROFOIL_FIELDS if chain else ():  # the named file's own stay as written (summaries quote them)
        table = data.get(part)
        if isinstance(table, dict) and isinstance(table.get("aerofoil_file"), str):
            table["aerofoil_file"] = str((path.parent / table["aerofoil_file"]).resolve())
    if "base" not in data:
        return data
    base = data.pop("base")
    if not isinstance(base, str):
        raise ValueError(f"{path}: field 'base' must be the path of another case file (a string), not {base!r}")
    return _merged(_read_case_table(path.parent / base, chain + (path.resolve(),)), data)


def load_aircraft(path) -> AircraftConfig:
    """Read the case file ``path`` into an AircraftConfig (the shipped one:
    ``gkflight.cases.paths.DEFAULT_AIRCRAFT``).

    Aerofoil files are resolved relative to the case file that names them.  A variant names
    ``base = "OTHER.toml"`` (relative to itself) and sets only the fields it changes; its
    sub-tables replace only the fields they set.  Raises ValueError naming the file and field
    for any missing, unknown or out-of-range field.
    """
    if path is None:
        raise TypeError("load_aircraft needs a case-file path (the shipped one: gkflight.cases.paths.DEFAULT_AIRCRAFT)")
    path = Path(path)
    data = _read_case_table(path, ())
    source = str(path)
    config = _build(AircraftConfig, data, source, "", extra={"source": source})
    wing = dataclasses.replace(config.wing, aerofoil=_load_aerofoil(path, config.wing.aerofoil_file, "wing.aerofoil_file"))
    htail = dataclasses.replace(config.horizontal_tail, aerofoil=_load_aerofoil(
        path, config.horizontal_tail.aerofoil_file, "horizontal_tail.aerofoil_file"))
    vtail = dataclasses.replace(config.vertical_tail, aerofoil=_load_aerofoil(
        path, config.vertical_tail.aerofoil_file, "vertical_tail.aerofoil_file"))
    return config.replace(wing=wing, horizontal_tail=htail, vertical_tail=vtail)
