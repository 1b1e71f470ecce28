"""Layouts of the aircraft's vectors: state x (``StateLayout``), control c at a node
(``ControlLayout``, ``CONTROLS``) and the input u of the variational step (``StepInputLayout``).

State x_k, size 13 + n_p::

    [ r_k (0:3)  inertial NED position of O
      q_k (3:7)  attitude quaternion, scalar first, body -> inertial
      v   (7:10) inertial velocity of O over [t_{k-1}, t_k]   (v_{k-1/2})
      omega (10:13) body angular velocity over [t_{k-1}, t_k]  (omega_{k-1/2})
      p  (13:13+n_p) Goman-Khrabrov separation state of every strip over [t_{k-1}, t_k]
                     (p_{k-1/2}, staggered like v)
      lag (13+n_p:13+n_p+n_lag) the lagged angle x_{k-1/2} (rad) of every strip whose section has a
                     lagged-angle drive (``gk_drive`` "lag" or "pade", ``angle_lag``), in strip order
      gamma (.. + n_gamma) the circulation Gamma_{k-1/2} (m^2/s) of every horseshoe of the unsteady
                     lifting line (``induced = "unsteady-lifting-line"``: the strips, then the
                     carry-through; ``induced.relaxed_circulation``), staggered like v ]

n_p = number of strips for ``aero="gk"``, 0 for "quasistatic" and "none"; n_lag = number of
``lagged`` strips for ``aero="gk"`` (0 with the Taylor drive: the state is then as before); n_gamma =
number of horseshoes with the unsteady lifting line (0 otherwise).  The aerodynamic states p, lag and
gamma together are ``gk`` (the state's tail after ``base``).  Strip order: left
wing (root -> tip), right wing (root -> tip), horizontal tail (port -> starboard), vertical tail
(root -> tip); ``Aircraft.strip_names``.

Control at a node c_k, size 15::

    [ throttle (0, in [0, 1]), elevator (1, rad, trailing edge down > 0),
      rudder (2, rad, trailing edge to port > 0),
      sweep_left, dihedral_left, incidence_left, sweep_right, dihedral_right,
      incidence_right (3:9, rad), the six joint rates in the same order (9:15, rad/s) ]

Entries 3:15 (``ControlLayout.joints``) are the joint angles and rates, the multibody
Lagrangian parameter theta = [s, s_dot] of ``variational``.  Every index goes through these
layouts (docs/aircraft.md).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import casadi as ca
import numpy as np

from . import variational as vi
from .airframe import JOINT_NAMES

__all__ = ["AERO_MODES", "WING_SIDES", "WINGS", "SURFACE_CONTROLS", "ANGLE_NAMES", "RATE_NAMES", "CONTROL_NAMES",
           "BASE_STATE_NAMES", "StateLayout", "ControlLayout", "CONTROLS", "StepInputLayout"]

AERO_MODES = ("gk", "quasistatic", "none")
WING_SIDES = ("left", "right")
#: The wings in multibody, strip and control order: (name, side), side -1 port, +1 starboard.
WINGS = (("left_wing", -1), ("right_wing", 1))
SURFACE_CONTROLS = ("throttle", "elevator", "rudder")
ANGLE_NAMES = tuple(f"{joint}_{side}" for side in WING_SIDES for joint in JOINT_NAMES)
RATE_NAMES = tuple(f"{name}_rate" for name in ANGLE_NAMES)
CONTROL_NAMES = SURFACE_CONTROLS + ANGLE_NAMES + RATE_NAMES
BASE_STATE_NAMES = ("r_north", "r_east", "r_down", "q0", "q1", "q2", "q3",
                    "v_north", "v_east", "v_down", "omega_x", "omega_y", "omega_z")


@dataclass(frozen=True)
class StateLayout:
    """Names and slices of the aircraft state vector (see module docstring).

    The slices ``r, q, v, omega`` also address the 13 rigid-body entries alone (``base``);
    ``lagged`` names the strips that carry a lagged angle (a subset of ``strip_names``, in order);
    ``circulations`` the horseshoes whose circulation the state carries (the unsteady lifting line).
    """

    strip_names: tuple
    aero: str
    lagged: tuple = ()
    circulations: tuple = ()

    def __post_init__(self):
        if [n for n in self.strip_names if n in self.lagged] != list(self.lagged):
            raise ValueError(f"StateLayout.lagged must be strip names in strip order, got {self.lagged!r}")

    r: ClassVar[slice] = vi.R_SLICE
    q: ClassVar[slice] = vi.Q_SLICE
    v: ClassVar[slice] = vi.V_SLICE
    omega: ClassVar[slice] = vi.OMEGA_SLICE
    base: ClassVar[slice] = slice(0, vi.STATE_SIZE)

    @property
    def n_p(self) -> int:
        return len(self.strip_names) if self.aero == "gk" else 0

    @property
    def p(self) -> slice:
        return slice(self.base.stop, self.base.stop + self.n_p)

    @property
    def n_lag(self) -> int:
        return len(self.lagged) if self.aero == "gk" else 0

    @property
    def lag(self) -> slice:
        return slice(self.p.stop, self.p.stop + self.n_lag)

    @property
    def n_gamma(self) -> int:
        return len(self.circulations) if self.aero != "none" else 0

    @property
    def gamma(self) -> slice:
        return slice(self.lag.stop, self.lag.stop + self.n_gamma)

    @property
    def n_gk(self) -> int:
        """The aerodynamic states after ``base``: separations, lagged angles and circulations."""
        return self.n_p + self.n_lag + self.n_gamma

    @property
    def gk(self) -> slice:
        return slice(self.base.stop, self.base.stop + self.n_gk)

    @property
    def size(self) -> int:
        return self.base.stop + self.n_gk

    @property
    def names(self) -> tuple:
        return (BASE_STATE_NAMES + tuple(f"p:{name}" for name in self.strip_names[: self.n_p])
                + tuple(f"lag:{name}" for name in self.lagged[: self.n_lag])
                + tuple(f"gamma:{name}" for name in self.circulations[: self.n_gamma]))

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"unknown state name {name!r}") from None


@dataclass(frozen=True)
class ControlLayout:
    """Names and slices of the control vector at one node (see module docstring).

    ``c[joints]`` are the joint angles and rates (the multibody parameter theta of
    ``variational``); inside them the angles are ``joint_angles`` and the rates ``joint_rates``
    (each in ANGLE_NAMES order).
    """

    names: ClassVar[tuple] = CONTROL_NAMES
    throttle: ClassVar[int] = 0
    elevator: ClassVar[int] = 1
    rudder: ClassVar[int] = 2
    surfaces: ClassVar[slice] = slice(0, 3)
    angles: ClassVar[slice] = slice(3, 9)
    rates: ClassVar[slice] = slice(9, 15)
    joints: ClassVar[slice] = slice(3, 15)
    joint_angles: ClassVar[slice] = slice(0, 6)
    joint_rates: ClassVar[slice] = slice(6, 12)
    size: ClassVar[int] = 15

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"unknown control name {name!r}; known: {', '.join(self.names)}") from None

    def surface_index(self, name: str) -> int:
        """Index of surface control ``name`` (throttle, elevator, rudder) inside ``c[surfaces]``."""
        if name not in SURFACE_CONTROLS:
            raise ValueError(f"unknown surface control {name!r}; known: {', '.join(SURFACE_CONTROLS)}")
        return self.index(name) - self.surfaces.start

    def pack(self, throttle=0.0, elevator=0.0, rudder=0.0, angles=(0.0,) * 6, rates=(0.0,) * 6) -> np.ndarray:
        """Control vector from its parts (angles and rates in ANGLE_NAMES order, rad)."""
        out = np.zeros(self.size)
        out[self.throttle], out[self.elevator], out[self.rudder] = throttle, elevator, rudder
        out[self.angles] = np.asarray(angles, float).reshape(len(ANGLE_NAMES))
        out[self.rates] = np.asarray(rates, float).reshape(len(RATE_NAMES))
        return out

    def symmetric(self, throttle=0.0, elevator=0.0, sweep=0.0, dihedral=0.0, incidence=0.0,
                  sweep_rate=0.0, dihedral_rate=0.0, incidence_rate=0.0, rudder=0.0) -> np.ndarray:
        """Symmetric-wing control vector (both wings at the same angles, rad): longitudinal studies."""
        wing = [sweep, dihedral, incidence]
        wing_rate = [sweep_rate, dihedral_rate, incidence_rate]
        return self.pack(throttle, elevator, rudder, wing * len(WINGS), wing_rate * len(WINGS))


CONTROLS = ControlLayout()


@dataclass(frozen=True)
class StepInputLayout:
    """The aircraft's input u of the variational step (``variational.build_step``)::

        u = [surfaces at t_{k-1}, t_k, t_{k+1} (3 each), p_{k-1/2} (n_p), alpha_{k-1/2} (n_p),
             U_{k-1/2} (n_p), lagged angles x_{k-1/2} (n_lag), circulations Gamma_{k-1/2} (n_gamma),
             parameters (n_parameters),
             wind of [t_{k-1}, t_k] (n_wind), wind of [t_k, t_{k+1}] (n_wind)]

    (surfaces = ``c[CONTROLS.surfaces]``; alpha and U of [t_{k-1}, t_k] feed the node inputs of
    the GK update, ``aerofoil.lag_step``; parameters (``ParameterLayout``) and winds (inertial,
    m/s) only in the parametric step).
    """

    n_p: int
    n_parameters: int = 0
    n_wind: int = 0
    n_lag: int = 0
    n_gamma: int = 0
    n_surfaces: ClassVar[int] = CONTROLS.surfaces.stop - CONTROLS.surfaces.start

    @property
    def surfaces_prev(self) -> slice:
        return slice(0, self.n_surfaces)

    @property
    def surfaces(self) -> slice:
        return slice(self.n_surfaces, 2 * self.n_surfaces)

    @property
    def surfaces_next(self) -> slice:
        return slice(2 * self.n_surfaces, 3 * self.n_surfaces)

    @property
    def p(self) -> slice:
        return slice(3 * self.n_surfaces, 3 * self.n_surfaces + self.n_p)

    @property
    def alpha_prev(self) -> slice:
        return slice(self.p.stop, self.p.stop + self.n_p)

    @property
    def airspeed_prev(self) -> slice:
        return slice(self.alpha_prev.stop, self.alpha_prev.stop + self.n_p)

    @property
    def lag(self) -> slice:
        return slice(self.airspeed_prev.stop, self.airspeed_prev.stop + self.n_lag)

    @property
    def gamma(self) -> slice:
        return slice(self.lag.stop, self.lag.stop + self.n_gamma)

    @property
    def parameters(self) -> slice:
        start = self.gamma.stop
        return slice(start, start + self.n_parameters)

    @property
    def wind_prev(self) -> slice:
        return slice(self.parameters.stop, self.parameters.stop + self.n_wind)

    @property
    def wind(self) -> slice:
        return slice(self.wind_prev.stop, self.wind_prev.stop + self.n_wind)

    @property
    def size(self) -> int:
        return self.wind.stop

    def pack(self, c_prev, c, c_next, p, alpha_prev, airspeed_prev, extra=None, lag=None, gamma=None):
        """u from the node controls, p_{k-1/2}, alpha_{k-1/2}, U_{k-1/2}, the lagged angles
        x_{k-1/2} (``lag``) and the circulations Gamma_{k-1/2} (``gamma``; CasADi); ``extra`` the
        parametric step's inputs (``aircraft_functions.ExtraInputs``: parameters and the two winds)."""
        parts = [c_prev[CONTROLS.surfaces], c[CONTROLS.surfaces], c_next[CONTROLS.surfaces]]
        if self.n_p:
            parts += [p, alpha_prev, airspeed_prev]
        if self.n_lag:
            parts += [lag]
        if self.n_gamma:
            parts += [gamma]
        if extra is not None and extra.parametric:
            parts += [extra.parameters, extra.wind_prev, extra.wind]
        return ca.vertcat(*parts)
