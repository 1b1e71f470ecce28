"""Strip theory: section geometry, local kinematics (alpha, U) and section loads.

Each lifting surface is cut into spanwise strips; each strip is a 2-D section at its
quarter-chord point r with unit vectors t (chord, trailing edge -> leading edge), n
(upward normal) and e (span), all fixed in its component frame (docs/aircraft.md, "Strip
theory"; frames in docs/integrator.md, "Conventions").  Wing strips are given in the wing
frame and carried to the body frame by the joint rotation R_w(s) of
:mod:`gkflight.dynamics.multibody` (``StripSet.placement``); tail strips are fixed in the body frame.

Kinematics (body frame, V = air velocity relative to the section):

    V   = w - (v + omega x r + dr/dt),      dr/dt = omega_rel x (R_w r_wing)
    V_t = V.t,  V_n = V.n                    (spanwise part dropped)
    alpha = atan2(V_n, -V_t),  U = sqrt(V_t^2 + V_n^2)

Loads per strip of chord c and width w (q = rho U^2 / 2):

    L = 1/2 rho c w c_l U (V_n t - V_t n)     (perpendicular to V, +n at alpha = 0)
    D = 1/2 rho c w c_d U (V_t t + V_n n)     (along V)
    M = 1/2 rho c^2 w c_m U^2 (t x n)         (about the span axis at c/4, nose up)

Control surfaces (plain flaps; the seed does not model them): an effective-alpha shift
in attached flow, C = p C_att(alpha + tau delta) + (1 - p) C_sep(alpha), with the flap
effectiveness tau from the case file and delta > 0 trailing edge towards -n (elevator
trailing edge down, rudder trailing edge to port).  The separation state p is driven
by the geometric alpha.

Fuselage: drag only, F = 1/2 rho |V| (A_x V_x, A_n V_y, A_n V_z) in body axes at the
fuselage drag point (A_x axial, A_n cross-flow drag area).

All functions build CasADi expressions (SX or MX, column vectors); geometry is numpy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .aerofoil import AerofoilParameters, attached, p0, separated
from .airframe import FuselageConfig, TailSurfaceConfig, WingConfig
from .multibody import joint_angular_velocity, joint_rotation, wing_joints

__all__ = ["AIRSPEED_FLOOR", "StripSet", "wing_strips", "horizontal_tail_strips", "vertical_tail_strips",
           "section_air_velocity", "section_flow", "section_coefficients", "quasistatic_separation", "section_loads",
           "fuselage_drag", "strip_semichords", "mirror_images"]

#: Floor (m/s) inside U = sqrt(V_t^2 + V_n^2 + floor^2), keeps derivatives finite at U = 0.
AIRSPEED_FLOOR = 1e-9


@dataclass(frozen=True)
class StripSet:
    """Strips of one surface in its component frame (numpy arrays, one row per strip).

    ``component`` is "fuselage" (body frame) or the name of a wing ("left_wing",
    "right_wing"; wing frame, origin at the hinge ``hinge_m`` in the body frame).  A wing's
    set stores its place in the multibody: ``wing_index`` (its wing in ``Multibody.wings``
    and its joints in ``ControlLayout.joints``, ``multibody.wing_joints``) and ``side`` (+1 starboard, -1 port);
    body-fixed sets have ``wing_index`` None and side 0.  ``flap`` names the control that
    deflects this surface's flap ("elevator", "rudder") or is "" for none.
    """

    name: str
    component: str
    quarter_chord_m: np.ndarray
    chord_axis: np.ndarray
    normal_axis: np.ndarray
    span_axis: np.ndarray
    chord_m: np.ndarray
    width_m: np.ndarray
    aerofoil: AerofoilParameters
    flap: str = ""
    flap_effectiveness: float = 0.0
    hinge_m: tuple = (0.0, 0.0, 0.0)
    wing_index: int | None = None
    side: int = 0
    added_mass: bool = False  # Theodorsen's non-circulatory loads (dynamics/induced.py)

    def __post_init__(self):
        if (self.wing_index is None) != (self.side == 0) or self.side not in (-1, 0, 1):
            raise ValueError(f"strip set {self.name!r}: a wing needs wing_index and side +-1, a body-fixed "
                             f"surface neither (got wing_index {self.wing_index}, side {self.side})")

    @property
    def is_wing(self) -> bool:
        return self.wing_index is not None

    def placement(self, joint_angles, joint_rates):
        """(R, hinge, omega_rel) of this set's frame for the joint angles and rates of all wings
        (the order of ``ControlLayout.joints``, ``multibody.wing_joints``): rotation to the body frame, origin in the body
        frame, relative angular velocity; (I, 0, 0) for a body-fixed set.  CasADi or numpy input."""
        if not self.is_wing:
            return ca.DM.eye(3), ca.DM.zeros(3), ca.DM.zeros(3)
        joints = wing_joints(self.wing_index)
        s = [joint_angles[k] for k in range(joints.start, joints.stop)]
        s_dot = [joint_rates[k] for k in range(joints.start, joints.stop)]
        return (joint_rotation(self.side, *s), ca.DM(self.hinge_m),
                joint_angular_velocity(self.side, *s, *s_dot))

    @property
    def count(self) -> int:
        return int(self.chord_m.size)

    @property
    def area_m2(self) -> float:
        return float(np.sum(self.chord_m * self.width_m))

    def strip_names(self) -> list[str]:
        return [f"{self.name}[{i}]" for i in range(self.count)]


def _linear_chord(root, tip, fraction):
    return root + (tip - root) * fraction


def wing_strips(wing: WingConfig, side: int, name: str, wing_index: int) -> StripSet:
    """Equal-width strips of one wing in its wing frame (side +1 starboard, -1 port; wing
    ``wing_index`` of the multibody).

    Strip i spans [i, i+1] L/n from the hinge (L = semispan), quarter chord at
    (x_qc, side y_i, 0), chord linear root -> tip (midpoint rule: exact area).
    """
    if side not in (1, -1):
        raise ValueError(f"side must be +1 or -1, got {side}")
    n = wing.strips
    length = wing.semispan_m
    fraction = (np.arange(n) + 0.5) / n
    y = side * fraction * length
    points = np.column_stack([np.full(n, wing.quarter_chord_x_m), y, np.zeros(n)])
    ones = np.ones((n, 1))
    return StripSet(
        name=name, component=name, quarter_chord_m=points,
        chord_axis=ones * np.array([1.0, 0.0, 0.0]), normal_axis=ones * np.array([0.0, 0.0, -1.0]),
        span_axis=ones * np.array([0.0, float(side), 0.0]),
        chord_m=_linear_chord(wing.root_chord_m, wing.tip_chord_m, fraction),
        width_m=np.full(n, length / n), aerofoil=wing.aerofoil,
        hinge_m=(wing.hinge_point_m[0], side * wing.hinge_point_m[1], wing.hinge_point_m[2]),
        wing_index=int(wing_index), side=side, added_mass=wing.added_mass)


def horizontal_tail_strips(tail: TailSurfaceConfig) -> StripSet:
    """Strips across the full span of the horizontal tail (body frame), elevator flap."""
    n = tail.strips
    edges = np.linspace(-tail.span_m / 2, tail.span_m / 2, n + 1)
    y = 0.5 * (edges[1:] + edges[:-1])
    fraction = np.abs(y) / (tail.span_m / 2)
    incidence = math.radians(tail.incidence_deg)
    t = np.array([math.cos(incidence), 0.0, -math.sin(incidence)])
    normal = np.array([-math.sin(incidence), 0.0, -math.cos(incidence)])
    points = np.asarray(tail.root_quarter_chord_m) + np.column_stack([np.zeros(n), y, np.zeros(n)])
    ones = np.ones((n, 1))
    return StripSet(
        name="horizontal_tail", component="fuselage", quarter_chord_m=points,
        chord_axis=ones * t, normal_axis=ones * normal, span_axis=ones * np.array([0.0, 1.0, 0.0]),
        chord_m=_linear_chord(tail.root_chord_m, tail.tip_chord_m, fraction),
        width_m=np.diff(edges), aerofoil=tail.aerofoil,
        flap="elevator", flap_effectiveness=tail.flap_effectiveness, added_mass=tail.added_mass)


def vertical_tail_strips(tail: TailSurfaceConfig) -> StripSet:
    """Strips of the fin from its root upward (-z), normal +y (starboard), rudder flap."""
    n = tail.strips
    fraction = (np.arange(n) + 0.5) / n
    height = fraction * tail.span_m
    incidence = math.radians(tail.incidence_deg)
    t = np.array([math.cos(incidence), math.sin(incidence), 0.0])
    normal = np.array([-math.sin(incidence), math.cos(incidence), 0.0])
    points = np.asarray(tail.root_quarter_chord_m) + np.column_stack([np.zeros(n), np.zeros(n), -height])
    ones = np.ones((n, 1))
    return StripSet(
        name="vertical_tail", component="fuselage", quarter_chord_m=points,
        chord_axis=ones * t, normal_axis=ones * normal, span_axis=ones * np.array([0.0, 0.0, -1.0]),
        chord_m=_linear_chord(tail.root_chord_m, tail.tip_chord_m, fraction),
        width_m=np.full(n, tail.span_m / n), aerofoil=tail.aerofoil,
        flap="rudder", flap_effectiveness=tail.flap_effectiveness, added_mass=tail.added_mass)


# ----------------------------------------------------------------------------------------
# kinematics and loads of one section (CasADi column vectors)
# ----------------------------------------------------------------------------------------
def section_air_velocity(v_body, omega, point, point_rate, wind_body=None):
    """V = w - (v + omega x r + dr/dt): air velocity relative to the section, body frame."""
    velocity = v_body + ca.cross(omega, point) + point_rate
    return -velocity if wind_body is None else wind_body - velocity


def section_flow(air_velocity, chord_axis, normal_axis):
    """(alpha, U, V_t, V_n): alpha = atan2(V_n, -V_t), U = |(V_t, V_n)| (span part dropped)."""
    v_t = ca.dot(air_velocity, chord_axis)
    v_n = ca.dot(air_velocity, normal_axis)
    airspeed = ca.sqrt(v_t * v_t + v_n * v_n + AIRSPEED_FLOOR ** 2)
    return ca.atan2(v_n, -v_t), airspeed, v_t, v_n


def section_coefficients(alpha, p, params: AerofoilParameters, flap_shift=0.0):
    """(c_l, c_d, c_m) = p C_att(alpha + flap_shift) + (1 - p) C_sep(alpha)."""
    shifted = alpha + flap_shift
    out = []
    for name in ("lift", "drag", "moment"):
        shape = params.shape(name)
        out.append(p * attached(shifted, shape, params) + (1.0 - p) * separated(alpha, shape, params))
    return tuple(out)


def quasistatic_separation(alpha, params: AerofoilParameters):
    """p0(alpha), the separation state of the quasistatic model."""
    return p0(alpha, params)


def section_loads(v_t, v_n, airspeed, chord_axis, normal_axis, chord, width, cl, cd, cm, density):
    """(force, moment about the quarter chord) of one strip, in the frame of t and n."""
    scale = 0.5 * density * chord * width
    lift = scale * cl * airspeed * (v_n * chord_axis - v_t * normal_axis)
    drag = scale * cd * airspeed * (v_t * chord_axis + v_n * normal_axis)
    moment = scale * chord * cm * airspeed * airspeed * ca.cross(chord_axis, normal_axis)
    return lift + drag, moment


def fuselage_drag(air_velocity, fuselage: FuselageConfig, density):
    """Fuselage drag force (body frame) at the drag point: 1/2 rho |V| diag(A_x, A_n, A_n) V."""
    speed = ca.sqrt(ca.sumsqr(air_velocity) + AIRSPEED_FLOOR ** 2)
    areas = ca.DM([fuselage.axial_drag_area_m2, fuselage.crossflow_drag_area_m2,
                   fuselage.crossflow_drag_area_m2])
    return 0.5 * density * speed * areas * air_velocity


def strip_semichords(strips) -> np.ndarray:
    """Semichord b = c/2 of every strip of the strip sets ``strips`` (m), in strip order."""
    return np.concatenate([0.5 * s.chord_m for s in strips])


def mirror_images(strips) -> dict:
    """{strip index: index of its mirror image} of the strips whose image comes first in
    ``strips``: the right wing's strip i (the left wing's strip i), the horizontal tail's strips of
    its second half (strip n-1-i); the fin's strips are their own images."""
    start, offsets = 0, {}
    for s in strips:
        offsets[s.name] = start
        start += s.count
    out = {}
    for s in strips:
        for i in range(s.count):
            if s.name == "right_wing" and "left_wing" in offsets:
                out[offsets[s.name] + i] = offsets["left_wing"] + i
            elif s.name == "horizontal_tail" and s.count - 1 - i < i:
                out[offsets[s.name] + i] = offsets[s.name] + s.count - 1 - i
    return out
