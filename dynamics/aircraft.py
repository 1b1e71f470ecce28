"""The aircraft: multibody + strips + propulsion as ONE discrete step casadi.Function.

Layouts of the state x, the control c at a node and the step input u: ``gkflight.dynamics.layouts``
(``StateLayout``: x = [r, q, v, omega, p], ``ControlLayout``: c = [throttle, elevator, rudder, joint
angles, joint rates]); they are importable from here too.  Modules: ``layouts`` (the vectors),
``aero_model`` (flow and loads of an interval), ``aircraft_functions`` (the Functions' builders),
this one (assembly and the ``Aircraft``).

Step Function ``Aircraft.step``::

    step(x_k, c_prev, c, c_next) -> (x_next, health)

c_prev, c, c_next are the controls at t_{k-1}, t_k, t_{k+1}: the variational step
touches these three nodes (the Lagrangian is evaluated with the joint angles at the
nodes); throttle, elevator and rudder act on an interval as the mean of its end-node
values.  ``health = [max |DEL residual|, |phi|^2]`` (see ``variational.check_health``).
Jacobians come from CasADi AD through the Newton rootfinder (implicit function theorem).
Residual form (for transcriptions): ``Aircraft.defect(x_k, x_next, c_prev, c, c_next)`` is zero
exactly when x_next = step(...)[0] (docs/aircraft.md, "Residual form of the step").

Parametric Functions (``Aircraft.parametric``; docs/aircraft.md, "Parametric step and wind"): the
same Functions with the dispersed quantities (``parameters.ParameterLayout``) and the inertial
winds of [t_{k-1}, t_k] and [t_k, t_{k+1}] (``wind``) as inputs,
``step(x, c_prev, c, c_next, parameters, wind_prev, wind)``; the Functions above are the baked
ones (the case file's numbers in the graph, still air).  Mass parameters join the joints in
the discrete Lagrangian's parameter theta, the others and the winds join the integrator input u.

Every index into x, c and the integrator input goes through ``StateLayout``, ``ControlLayout``
and ``StepInputLayout``; ``build_aircraft`` composes the small builders of ``aircraft_functions``
over one ``aero_model.AeroModel``.

Aerodynamics of the interval [t_a, t_b] are evaluated at its midpoint: attitude
q_mid = (q_a + q_b)/|q_a + q_b|, joint angles and rates the mean of the node values,
velocities the interval's v, omega.  GK update (``aerofoil.lag_step``: the exponential
midpoint rule on the dual grid, inputs at the node t_k)::

    alpha_k = alpha_{k-1/2} + wrap(alpha_{k+1/2} - alpha_{k-1/2}) / 2
    alpha_dot_k = wrap(alpha_{k+1/2} - alpha_{k-1/2}) / h,   U_k = (U_{k-1/2} + U_{k+1/2}) / 2
    p_{k+1/2} = p0* + (p_{k-1/2} - p0*) exp(-h / tau1),  p0* = p0(alpha_k - tau2 alpha_dot_k)

with tau1, tau2 from U_k; alpha_{k-1/2}, U_{k-1/2} are recomputed from x_k.  A section with a
lagged-angle drive (``gk_drive`` "lag" or "pade") has p0* = p0(alpha_d) of its strips' lagged
angles x_{k-1/2} -> x_{k+1/2}, more state entries (``StateLayout.lag``; ``angle_lag.lag_drive_step``).  The state's p is
p_{k-1/2}, the separation of the interval [t_{k-1}, t_k]; the loads of [t_k, t_{k+1}] use
p_{k+1/2} (so the previous interval, seen from x_{k+1}, uses exactly the same p and the
discrete forces are consistent between steps).  Second order in h (docs/aircraft.md).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from . import quaternion as quat
from . import variational as vi
from .aero_model import AeroModel, IntervalFlow, interval_flow, interval_loads
from .aircraft_functions import ParametricFunctions, build_functions, kinematics_function
from .angle_lag import uses_angle_lag
from .airframe import AircraftConfig, load_aircraft
from .induced import check_lifting_line_layout, circulation_names
from .layouts import (AERO_MODES, ANGLE_NAMES, BASE_STATE_NAMES, CONTROL_NAMES, CONTROLS, RATE_NAMES,
                      SURFACE_CONTROLS, WING_SIDES, WINGS, ControlLayout, StateLayout, StepInputLayout)
from .multibody import Multibody, RigidComponent, Wing
from .parameters import ParameterLayout
from .strip import horizontal_tail_strips, strip_semichords, vertical_tail_strips, wing_strips
from .wind import WIND_SIZE

__all__ = ["AERO_MODES", "WING_SIDES", "WINGS", "SURFACE_CONTROLS", "ANGLE_NAMES", "RATE_NAMES", "CONTROL_NAMES",
           "BASE_STATE_NAMES", "StateLayout", "ControlLayout", "CONTROLS", "StepInputLayout", "IntervalFlow",
           "interval_flow", "interval_loads", "ParametricFunctions", "SymmetricFunctions", "Aircraft", "build_multibody", "build_strips",
           "strip_semichords", "state_layout_of", "build_aircraft", "aircraft_parameter_layout"]


def build_multibody(config: AircraftConfig, gravity: float | None = None) -> Multibody:
    """Multibody of the airframe: fuselage plus the wings in ``WINGS`` order (left, right)."""
    fus = config.fuselage.mass
    body = RigidComponent("fuselage", fus.mass_kg, fus.centre_of_mass_m, fus.inertia_tensor())
    wm = config.wing.mass
    right = Wing(RigidComponent("right_wing", wm.mass_kg, wm.centre_of_mass_m, wm.inertia_tensor()),
                 config.wing.hinge_point_m, 1)
    wings = tuple(right if side == right.side else right.mirrored(name) for name, side in WINGS)
    g = config.environment.gravity_m_s2 if gravity is None else gravity
    return Multibody(body, wings, g)


def build_strips(config: AircraftConfig) -> tuple:
    """Strip sets in state order: the wings (``WINGS`` order), horizontal tail, vertical tail."""
    wings = tuple(wing_strips(config.wing, side, name, wing_index=i) for i, (name, side) in enumerate(WINGS))
    return wings + (horizontal_tail_strips(config.horizontal_tail), vertical_tail_strips(config.vertical_tail))


def state_layout_of(strips, aero: str, induced: str = "none") -> StateLayout:
    """The state layout of ``strips`` with aerodynamics ``aero``: every strip's p, a lagged angle for
    every strip whose section has a lagged-angle drive (``angle_lag.uses_angle_lag``), and with
    ``induced = "unsteady-lifting-line"`` the circulation of every horseshoe (``induced.circulation_names``)."""
    names = tuple(name for s in strips for name in s.strip_names())
    lagged = tuple(name for s in strips if uses_angle_lag(s.aerofoil) for name in s.strip_names())
    circulations = circulation_names(strips) if induced == "unsteady-lifting-line" else ()
    return StateLayout(names, aero, lagged, circulations)


def _check_strip_placement(strips, multibody: Multibody) -> None:
    """Every wing strip set sits on its multibody wing (same side and hinge)."""
    for strip_set in strips:
        if strip_set.is_wing:
            wing = multibody.wings[strip_set.wing_index]
            if wing.side != strip_set.side or not np.allclose(wing.hinge, strip_set.hinge_m):
                raise ValueError(f"{strip_set.name}: strip side {strip_set.side}, hinge {strip_set.hinge_m} != "
                                 f"multibody wing {strip_set.wing_index} side {wing.side}, hinge {wing.hinge}")

# ----------------------------------------------------------------------------------------
# the aircraft
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SymmetricFunctions:
    """The aircraft's ``step`` and ``defect`` (same inputs and outputs) for symmetric flight:
    equal to them on a mirror-symmetric state and controls, wrong otherwise."""

    step: ca.Function
    defect: ca.Function


@dataclass(frozen=True)
class Aircraft:
    """An assembled aircraft and its CasADi Functions (see module docstring).

    Functions (all casadi.Function, named inputs and outputs):
      step(x, c_prev, c, c_next) -> (x_next, health)
      rollout_step(x, c_prev, c, c_next) -> (x_next, health, alpha, U, alpha_rate)
          the step plus strip alpha, U over [t_k, t_{k+1}] and alpha_dot_k (for mapaccum)
      defect(x, x_next, c_prev, c, c_next) -> defect: residual form of the step (SX), zero
          exactly when x_next = step(...)[0]; rows [r, q] kinematics, [v, omega] the DEL
          equation (N s), [p] the GK update (docs/aircraft.md, "Residual form of the step");
          with the lifting line x_next - step(...)[0] (MX, docs/aero_extensions.md)
      interval(x, c_prev, c) -> (alpha, U, force_body, torque_body, aero_power,
          thrust_power, energy) of the interval [t_{k-1}, t_k] described by x_k
          (energy = T + V at the interval midpoint, J)
      p0_of_interval(x, c_prev, c) -> p0: quasistatic p0(alpha) of every strip over that interval,
          then (lagged-angle drives) the lagged angles at rest, alpha, then (unsteady lifting line) the
          steady circulations: the states ``layout.gk`` at rest
      new_interval(x, x_next[base], c, c_next, alpha_prev, U_prev) -> (p_next, alpha, U, alpha_rate,
          gk_next): the GK update p_{k-1/2} -> p_{k+1/2} and the strip flow of [t_k, t_{k+1}]
          (alpha_prev, U_prev: alpha and U of [t_{k-1}, t_k]); gk_next the state's ``layout.gk``
      kinematics(v_body, omega, joints) -> (alpha, U) of every strip for a body held
          at velocity v_body and rate omega with joint angles and rates ``joints`` (12)
      centre_of_mass_body(angles[6]) -> com: centre of mass (body frame)
    ``integrator_step`` is the variational step of the 13 rigid-body entries (u in
    ``step_input_layout``).  These are built with the case file's numbers in the expression
    graph and still air; ``parametric`` (built on first use) has the same Functions with the
    parameters (``parameter_layout``) and the interval winds as inputs.
    """

    config: AircraftConfig
    aero: str
    h: float
    state_layout: StateLayout
    control_layout: ControlLayout
    step_input_layout: StepInputLayout
    strips: tuple
    multibody: Multibody
    discrete_lagrangian: vi.DiscreteLagrangian
    step_residual: vi.StepResidual
    integrator_step: vi.Step
    step: ca.Function
    rollout_step: ca.Function
    defect: ca.Function
    interval: ca.Function
    p0_of_interval: ca.Function
    new_interval: ca.Function
    kinematics: ca.Function
    centre_of_mass_body: ca.Function
    parameter_layout: ParameterLayout
    newton_tol: float
    max_iter: int

    @cached_property
    def parametric(self) -> ParametricFunctions:
        """The Functions with the parameters and the interval winds as inputs (built once, on
        first use; docs/aircraft.md, "Parametric step and wind")."""
        return self._parametric(mirrored=False)

    @cached_property
    def symmetric(self) -> SymmetricFunctions:
        """``step`` and ``defect`` for symmetric flight only, the mirror images' strip flows
        reflected, not computed (``AeroModel.mirrored``; built once, on first use; docs/ocp.md,
        "Symmetric flight")."""
        functions = build_functions(self.config, self.multibody, self.strips, self.state_layout, self.aero,
                                    self.h, self.newton_tol, self.max_iter, None, mirrored=True)
        return SymmetricFunctions(functions["step"], functions["defect"])

    @cached_property
    def symmetric_parametric(self) -> ParametricFunctions:
        """:attr:`parametric` for symmetric flight only (no side wind), as :attr:`symmetric`."""
        return self._parametric(mirrored=True)

    def _parametric(self, mirrored: bool) -> ParametricFunctions:
        functions = build_functions(self.config, self.multibody, self.strips, self.state_layout, self.aero,
                                    self.h, self.newton_tol, self.max_iter, self.parameter_layout, mirrored)
        names = [f.name for f in dataclasses.fields(ParametricFunctions) if f.name != "layout"]
        return ParametricFunctions(layout=self.parameter_layout, **{n: functions[n] for n in names})

    def parameters(self, parameters=None) -> np.ndarray:
        """The parameter vector: nominal for None, a dict of overrides of it, or a vector (checked)."""
        if parameters is None:
            return self.parameter_layout.nominal
        if isinstance(parameters, dict):
            return self.parameter_layout.pack(parameters)
        return self.parameter_layout.check(parameters)

    @property
    def strip_names(self) -> tuple:
        return self.state_layout.strip_names

    @property
    def n_strips(self) -> int:
        return len(self.state_layout.strip_names)

    def strip_index(self, name: str) -> int:
        try:
            return self.strip_names.index(name)
        except ValueError:
            raise ValueError(f"unknown strip {name!r}; strips are e.g. {self.strip_names[0]}") from None

    def semichords(self) -> np.ndarray:
        """Semichord b = c/2 of every strip (m), in strip order."""
        return strip_semichords(self.strips)

    @cached_property
    def strip_aerofoils(self) -> tuple:
        """AerofoilParameters of every strip, in strip order."""
        return tuple(s.aerofoil for s in self.strips for _ in range(s.count))

    @cached_property
    def valid_alpha_bounds(self) -> tuple:
        """(low, high): arrays (n_strips) of the angle range (rad) each strip's section was
        identified on (``AerofoilParameters.valid_alpha_deg``); outside it the model extrapolates."""
        bounds = np.radians([params.valid_alpha_deg for params in self.strip_aerofoils]).reshape(-1, 2)
        return bounds[:, 0].copy(), bounds[:, 1].copy()

    def outside_valid_alpha(self, alpha) -> np.ndarray:
        """Boolean array like ``alpha`` (..., n_strips, rad): True where a strip's alpha leaves
        its section's valid range (``AerofoilParameters.covers``)."""
        alpha = np.asarray(alpha, float)
        if alpha.shape[-1:] != (self.n_strips,):
            raise ValueError(f"alpha must have {self.n_strips} strips in its last axis, got shape {alpha.shape}")
        outside = np.zeros(alpha.shape, bool)
        start = 0
        for strip_set in self.strips:
            columns = slice(start, start + strip_set.count)
            outside[..., columns] = ~strip_set.aerofoil.covers(alpha[..., columns])
            start = columns.stop
        return outside

    # -- initial state ---------------------------------------------------------------
    def initial_state(self, position=(0.0, 0.0, 0.0), attitude=(1.0, 0.0, 0.0, 0.0),
                      velocity=(0.0, 0.0, 0.0), angular_velocity=(0.0, 0.0, 0.0),
                      control_prev=None, control=None, separation=None, parameters=None,
                      wind=None) -> np.ndarray:
        """x_0 at rest in the given motion: inertial ``velocity`` of O, body ``angular_velocity``.

        Discrete momentum matched to the continuous one at t_0 (variational.initial_state);
        the GK states start at their quasistatic value p0(alpha) of the first interval
        unless ``separation`` (n_strips) is given, lagged angles (``layout.lag``) at that interval's alpha.  ``parameters`` (see ``parameters()``) and
        ``wind`` (inertial, 3, of the first interval) use the parametric Functions.
        """
        layout = self.state_layout
        control = CONTROLS.pack() if control is None else np.asarray(control, float)
        control_prev = control if control_prev is None else np.asarray(control_prev, float)
        parametric = parameters is not None or wind is not None
        theta_prev, theta = control_prev[CONTROLS.joints], control[CONTROLS.joints]
        dlag = self.discrete_lagrangian
        if parametric:
            values = self.parameters(parameters)
            wind = np.zeros(WIND_SIZE) if wind is None else np.asarray(wind, float).reshape(WIND_SIZE)
            mass = values[self.parameter_layout.mass]
            theta_prev, theta = np.concatenate([theta_prev, mass]), np.concatenate([theta, mass])
            dlag = self.parametric.discrete_lagrangian
        x = np.zeros(layout.size)
        x[layout.base] = vi.initial_state(dlag, position, attitude, velocity, angular_velocity, theta_prev, theta)
        if layout.n_gk == 0:
            return x
        if parametric:
            rest = np.array(self.parametric.p0_of_interval(x, control_prev, control, values, wind)).ravel()
        else:
            rest = np.array(self.p0_of_interval(x, control_prev, control)).ravel()
        x[layout.gk] = rest  # p0 and the lagged angles at rest
        if separation is not None:
            x[layout.p] = np.asarray(separation, float).reshape(layout.n_p)
        return x

    def level_flight_state(self, speed, pitch=0.0, altitude=100.0, control=None) -> np.ndarray:
        """Wings-level flight along north at ``speed`` (m/s) with pitch attitude ``pitch`` (rad)
        and the velocity along the horizon (so alpha = pitch for a straight wing)."""
        q = quat.from_euler(0.0, pitch, 0.0)
        return self.initial_state(position=(0.0, 0.0, -altitude), attitude=np.asarray(q, float),
                                  velocity=(speed, 0.0, 0.0), control=control)

    # -- output helpers --------------------------------------------------------------
    def energy(self, x, c_prev, c) -> float:
        """Mechanical energy T + V (J) of the interval ending at x (midpoint values)."""
        return float(self.interval(x=x, c_prev=c_prev, c=c)["energy"])

    def momentum(self, x, c_prev, c):
        """(P inertial, H inertial about the origin) of the unforced discrete momentum at x."""
        joints = self.control_layout.joints
        th_a, th_b = np.asarray(c_prev)[joints], np.asarray(c)[joints]
        base = np.asarray(x)[self.state_layout.base]
        P = self.step_residual.momentum(x=base, theta_prev=th_a, theta_k=th_b)["P"]
        H = self.step_residual.angular_momentum_inertial(x=base, theta_prev=th_a, theta_k=th_b)["H"]
        return np.array(P).ravel(), np.array(H).ravel()

    def centre_of_mass(self, x, joint_angles) -> np.ndarray:
        x = np.asarray(x)
        return self.multibody.centre_of_mass_inertial(x[self.state_layout.r], x[self.state_layout.q], joint_angles)

def _resolve_config(config, gravity) -> AircraftConfig:
    if config is None:
        raise TypeError("build_aircraft needs an AircraftConfig or an aircraft case-file path "
                        "(the shipped one: gkflight.cases.paths.DEFAULT_AIRCRAFT)")
    if isinstance(config, (str, bytes)) or hasattr(config, "__fspath__"):
        config = load_aircraft(config)
    return config if gravity is None else config.with_gravity(gravity)


def build_aircraft(config: AircraftConfig | str | None = None, aero: str = "gk", h: float = 1e-3,
                   gravity: float | None = None, newton_tol: float = 1e-12, max_iter: int = 25) -> Aircraft:
    """Assemble the aircraft of ``config`` (AircraftConfig or case-file path; required).

    ``aero`` in {"gk", "quasistatic", "none"}; ``h`` the step (s); ``gravity`` overrides
    the case file.  Builds every expression once (SX, the case file's numbers baked in, still
    air) and returns an :class:`Aircraft`; its ``parametric`` Functions take the parameters and
    the wind as inputs.
    """
    if aero not in AERO_MODES:
        raise ValueError(f"aero must be one of {AERO_MODES}, got {aero!r}")
    h = float(h)
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"step size h must be positive, got {h}")
    config = _resolve_config(config, gravity)
    multibody = build_multibody(config)
    strips = build_strips(config)
    _check_strip_placement(strips, multibody)
    if config.induced in ("lifting-line", "unsteady-lifting-line"):
        check_lifting_line_layout(config, strips)
    layout = state_layout_of(strips, aero, config.induced)
    functions = build_functions(config, multibody, strips, layout, aero, h, newton_tol, max_iter, None)
    return Aircraft(config=config, aero=aero, h=h, state_layout=layout, control_layout=CONTROLS, strips=strips,
                    multibody=multibody, kinematics=kinematics_function(AeroModel(config, strips, aero, h)),
                    parameter_layout=ParameterLayout.build(multibody, strips), newton_tol=float(newton_tol),
                    max_iter=int(max_iter), **functions)


def aircraft_parameter_layout(config: AircraftConfig | str) -> ParameterLayout:
    """The parameter layout of the aircraft of ``config`` without building its Functions."""
    config = _resolve_config(config, None)
    return ParameterLayout.build(build_multibody(config), build_strips(config))
