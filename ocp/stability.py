"""Linearised stability of an operating point: exact discrete linearisation, modes, margin.

Coordinates (docs/stability.md).  The linear state is a chart of the step's state about the
operating point x* (trim), with the operating position advancing by h v* per step:

    r_north, r_east, r_down   position minus the trim position (m; kept by option)
    rot_x, rot_y, rot_z       rotation about the trim attitude, body axes:
                              q = q* (x) [sqrt(1 - |d/2|^2), d/2]  (no quaternion-norm direction)
    airspeed, alpha, beta     |v_b|, atan2(w_b, u_b), asin(v_b / |v_b|) of O's velocity
                              v_b = q^-1 v_{k-1/2} q over the last half step (m/s, rad)
    roll_rate, pitch_rate, yaw_rate    body angular velocity over the last half step (rad/s)
    p:<strip>                 GK separation states

The step reads three node controls, step(x_k, c_{k-1}, c_k, c_{k+1}); the exact discrete
system therefore carries the control memory (channels at nodes k and k-1, wing angles at
k-2) and takes the input channels u_k = (throttle, elevator, rudder, six wing angles) at
node k+1.  Wing-angle rates are the backward node difference (s_{k+1} - s_k) / h, so an
angle input carries its rate consistently.  The memory block is nilpotent: its roots are
z = 0 exactly ("input-memory roots", reported apart and never passed through log(z)/h).
``memory=False`` gives the reduced form with c_{k-1} = c_k = c_{k+1} = u_k (controls held
over the whole stencil, wing rates neglected): same eigenvalues, input timing off by O(h).

All Jacobians are exact (CasADi AD through the step's Newton solve); continuous-time roots
are s = log(z) / h.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import casadi as ca
import control
import numpy as np

from gkflight.dynamics import quaternion as quat
from gkflight.dynamics.aircraft import CONTROLS, Aircraft, StateLayout
from gkflight.dynamics.cache import per_aircraft
from gkflight.ocp.trim import TRIM_CONTROL_NAMES, OperatingPoint

__all__ = ["channel_maps", "ANGLE_CHANNELS", "CHART_POSITION", "CHART_P_START", "CHART_RATES", "CHART_ROTATION", "CHART_WIND",
           "GROUPS", "INPUT_NAMES", "LATERAL_GROUPS", "LONGITUDINAL_GROUPS", "MEMORY_PREFIX", "MODE_ORDER", "Mode",
           "NEUTRAL_TOL", "POSITION_NAMES", "RIGID_NAMES", "StaticMargin", "SymmetricSplit", "chart_history",
           "chart_jacobians", "chart_names", "continuous_roots", "find_mode", "from_chart", "full_state_jacobian",
           "linearise", "mean_aerodynamic_chord", "memory_roots", "mirror_partner", "modes", "moment_derivatives",
           "nominal_magnitude", "physical_block", "split", "state_from_chart", "state_names", "static_margin",
           "to_chart"]

POSITION_NAMES = ("r_north", "r_east", "r_down")
RIGID_NAMES = ("rot_x", "rot_y", "rot_z", "airspeed", "alpha", "beta", "roll_rate", "pitch_rate", "yaw_rate")
INPUT_NAMES = TRIM_CONTROL_NAMES                      # throttle, elevator, rudder, six wing angles
ANGLE_CHANNELS = CONTROLS.names[CONTROLS.angles]       # the six wing angles, the last inputs
MEMORY_PREFIX = "c["
NEUTRAL_TOL = 1e-10   # |z - 1| below which a root is neutral (s = 0); true neutral roots sit at 1e-13

# nominal magnitudes of the scaled mode shapes: 1 m, 1 m/s, 1 deg, 1 deg/s, 0.1 for p
_DEG = math.pi / 180


def nominal_magnitude(name: str) -> float:
    if name.startswith("p") and ":" in name:
        return 0.1
    if name.startswith("lag:"):  # a lagged angle of attack (rad), as alpha
        return _DEG
    if name.startswith("gamma:"):  # a circulation (m^2/s; about 0.5 on a wing strip at 15 m/s)
        return 0.1
    if name in ("rot_x", "rot_y", "rot_z", "alpha", "beta"):
        return _DEG
    if name.endswith("_rate"):
        return _DEG
    return 1.0


# ----------------------------------------------------------------------------------------
# chart
# ----------------------------------------------------------------------------------------
#: Slices of the chart coordinates xi (module docstring): position, rotation, (airspeed, alpha,
#: beta), body rates, then the GK states (separations p, lagged angles) from CHART_P_START.
CHART_POSITION, CHART_ROTATION, CHART_WIND, CHART_RATES = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
CHART_P_START = CHART_RATES.stop
#: The step state's slices (aircraft.StateLayout; p follows the rigid-body entries)
_R, _Q, _V, _OMEGA = StateLayout.r, StateLayout.q, StateLayout.v, StateLayout.omega


def _state_p(n_p: int) -> slice:
    return slice(StateLayout.base.stop, StateLayout.base.stop + n_p)


def _chart_p(n_p: int) -> slice:
    return slice(CHART_P_START, CHART_P_START + n_p)


def _wind_angles(q, v, ops):
    """(|v_b|, alpha, beta) of the inertial velocity v seen in the body axes of q."""
    vb = quat.rotate_inverse(q, v)
    speed = ops.sqrt(vb[0] ** 2 + vb[1] ** 2 + vb[2] ** 2)
    if ops is np:
        return np.array([float(speed), math.atan2(float(vb[2]), float(vb[0])), math.asin(float(vb[1]) / float(speed))])
    return ca.vertcat(speed, ca.atan2(vb[2], vb[0]), ca.asin(vb[1] / speed))


def to_chart(x, x_ref, n_p: int):
    """Chart coordinates of state x about x_ref: deviations of position, rotation, (airspeed,
    alpha, beta), body rates and p (casadi or numpy); see the module docstring."""
    ops = ca if isinstance(x, (ca.SX, ca.MX)) or isinstance(x_ref, (ca.SX, ca.MX)) else np
    p = _state_p(n_p)
    dq = quat.multiply(quat.conjugate(x_ref[_Q]), x[_Q])
    parts = [x[_R] - x_ref[_R], 2 * dq[quat.Q_VECTOR],
             _wind_angles(x[_Q], x[_V], ops) - _wind_angles(x_ref[_Q], x_ref[_V], ops),
             x[_OMEGA] - x_ref[_OMEGA], x[p] - x_ref[p]]
    if ops is np:
        return np.concatenate([np.ravel(np.asarray(p, float)) for p in parts])
    return ca.vertcat(*parts)


def from_chart(xi, x_ref, n_p: int):
    """Inverse of :func:`to_chart` (casadi)."""
    half = xi[CHART_ROTATION] / 2
    q = quat.multiply(x_ref[_Q], ca.vertcat(ca.sqrt(1 - ca.sumsqr(half)), half))
    wind = _wind_angles(x_ref[_Q], x_ref[_V], ca) + xi[CHART_WIND]
    speed, alpha, beta = wind[0], wind[1], wind[2]
    vb = speed * ca.vertcat(ca.cos(alpha) * ca.cos(beta), ca.sin(beta), ca.sin(alpha) * ca.cos(beta))
    return ca.vertcat(x_ref[_R] + xi[CHART_POSITION], q, quat.rotate(q, vb), x_ref[_OMEGA] + xi[CHART_RATES],
                      x_ref[_state_p(n_p)] + xi[_chart_p(n_p)])


def chart_names(aircraft: Aircraft) -> tuple:
    return POSITION_NAMES + RIGID_NAMES + aircraft.state_layout.names[aircraft.state_layout.gk]


@per_aircraft
def chart_jacobians(aircraft: Aircraft) -> ca.Function:
    """Function (x_ref, c) -> (A, B_prev, B, B_next) of the chart map at the trim (cached)."""
    layout = aircraft.state_layout
    n_p = layout.n_gk  # every GK state (p, lagged angles) is a chart coordinate
    n = CHART_P_START + n_p
    xi = ca.MX.sym("xi", n)
    x_ref = ca.MX.sym("x_ref", layout.size)
    cp, c, cn = (ca.MX.sym(name, CONTROLS.size) for name in ("c_prev", "c", "c_next"))
    x_next = aircraft.step(x=from_chart(xi, x_ref, n_p), c_prev=cp, c=c, c_next=cn)["x_next"]
    ref_next = ca.vertcat(x_ref[layout.r] + aircraft.h * x_ref[layout.v], x_ref[layout.r.stop:])
    xi_next = to_chart(x_next, ref_next, n_p)
    jac = ca.Function("chart_step_jacobians", [xi, x_ref, cp, c, cn],
                      [ca.jacobian(xi_next, xi), ca.jacobian(xi_next, cp), ca.jacobian(xi_next, c),
                       ca.jacobian(xi_next, cn)])
    at_trim = ca.Function("linearisation", [x_ref, c], jac(ca.DM.zeros(n), x_ref, c, c, c),
                          ["x_ref", "c"], ["A", "B_prev", "B", "B_next"])
    return at_trim


def full_state_jacobian(aircraft: Aircraft, op: OperatingPoint) -> np.ndarray:
    """d x_{k+1} / d x_k of the step in its own coordinates (four quaternion components)."""
    x = ca.MX.sym("x", aircraft.state_layout.size)
    c = ca.DM(op.control)
    jac = ca.Function("full_state_jacobian", [x], [ca.jacobian(aircraft.step(x=x, c_prev=c, c=c, c_next=c)["x_next"], x)])
    return np.array(jac(op.state))


# ----------------------------------------------------------------------------------------
# the linear system
# ----------------------------------------------------------------------------------------
def channel_maps() -> tuple:
    """(S, R, G): S (15 x 9) the input channels -> control entries (rates 0), R (15 x 6) the
    angle steps -> their rate entries (1/h later), G (6 x 9) the wing-angle channels of the nine."""
    S = np.zeros((CONTROLS.size, len(INPUT_NAMES)))
    for j, name in enumerate(INPUT_NAMES):
        S[CONTROLS.index(name), j] = 1.0
    R = np.zeros((CONTROLS.size, len(ANGLE_CHANNELS)))
    for j, name in enumerate(ANGLE_CHANNELS):
        R[CONTROLS.index(f"{name}_rate"), j] = 1.0
    G = np.zeros((len(ANGLE_CHANNELS), len(INPUT_NAMES)))
    for j, name in enumerate(ANGLE_CHANNELS):
        G[j, INPUT_NAMES.index(name)] = 1.0
    return S, R, G


def linearise(aircraft: Aircraft, op: OperatingPoint, position: bool = False, memory: bool = True,
              name: str | None = None) -> control.StateSpace:
    """Exact discrete linearisation at ``op``: ``control.StateSpace`` with dt = h.

    States: the chart coordinates (position only if ``position``), then with ``memory`` the
    control memory ``c[k]:<channel>``, ``c[k-1]:<channel>``, ``c[k-2]:<angle>``.  Inputs: the
    nine channels at node k+1 (INPUT_NAMES, rad / throttle fraction).  Outputs: the chart
    coordinates.
    """
    A, Bp, Bc, Bn = (np.array(m) for m in chart_jacobians(aircraft)(op.state, op.control))
    names = list(chart_names(aircraft))
    keep = np.arange(len(names)) if position else np.arange(CHART_POSITION.stop, len(names))
    A, Bp, Bc, Bn = A[np.ix_(keep, keep)], Bp[keep], Bc[keep], Bn[keep]
    names = [names[i] for i in keep]
    n, m, a = len(names), len(INPUT_NAMES), len(ANGLE_CHANNELS)
    S, R, _ = channel_maps()
    h = aircraft.h
    if not memory:
        return control.ss(A, (Bp + Bc + Bn) @ S, np.eye(n), np.zeros((n, m)), h, states=names,
                          inputs=list(INPUT_NAMES), outputs=names, name=name)
    # node controls from the channels: c_j = S u_j + R (s_j - s_{j-1}) / h
    # memory z = (u_k [m], u_{k-1} [m], s_{k-2} [a]); input u_{k+1}
    ang = np.zeros((a, m))                                 # the angle channels among the inputs
    ang[:, m - a:] = np.eye(a)
    Rh = R / h
    c_prev_of_mem = np.hstack([np.zeros((CONTROLS.size, m)), S + Rh @ ang, -Rh])
    c_of_mem = np.hstack([S + Rh @ ang, -Rh @ ang, np.zeros((CONTROLS.size, a))])
    c_next_of_mem = np.hstack([-Rh @ ang, np.zeros((CONTROLS.size, m + a))])
    c_next_of_u = S + Rh @ ang
    n_mem = 2 * m + a
    A_aug = np.zeros((n + n_mem, n + n_mem))
    A_aug[:n, :n] = A
    A_aug[:n, n:] = Bp @ c_prev_of_mem + Bc @ c_of_mem + Bn @ c_next_of_mem
    A_aug[n + m:n + 2 * m, n:n + m] = np.eye(m)            # u_{k-1}' = u_k
    A_aug[n + 2 * m:, n + m:n + 2 * m] = ang               # s_{k-2}' = s_{k-1}
    B_aug = np.zeros((n + n_mem, m))
    B_aug[:n] = Bn @ c_next_of_u
    B_aug[n:n + m] = np.eye(m)                              # u_k' = u_{k+1}
    memory_names = ([f"c[k]:{c}" for c in INPUT_NAMES] + [f"c[k-1]:{c}" for c in INPUT_NAMES]
                    + [f"c[k-2]:{c}" for c in ANGLE_CHANNELS])
    C = np.hstack([np.eye(n), np.zeros((n, n_mem))])
    return control.ss(A_aug, B_aug, C, np.zeros((n, m)), h, states=names + memory_names,
                      inputs=list(INPUT_NAMES), outputs=names, name=name)


def state_names(system) -> list:
    return [system.state_labels[i] for i in range(system.nstates)] if hasattr(system, "state_labels") \
        else list(system.state_index)


def _is_memory(name: str) -> bool:
    return name.startswith(MEMORY_PREFIX)


def memory_roots(system) -> np.ndarray:
    """Eigenvalues z of the control-memory block (exactly 0 for the exact system)."""
    names = state_names(system)
    mem = [i for i, n in enumerate(names) if _is_memory(n)]
    if not mem:
        return np.zeros(0)
    return np.linalg.eigvals(np.asarray(system.A)[np.ix_(mem, mem)])


def physical_block(system):
    """(A of the physical states, their names): the memory block does not feed back into them
    (block-triangular), so these are all roots except the input-memory ones."""
    names = state_names(system)
    phys = [i for i, n in enumerate(names) if not _is_memory(n)]
    return np.asarray(system.A)[np.ix_(phys, phys)], [names[i] for i in phys]


def continuous_roots(system) -> np.ndarray:
    """s = log(z) / h of the physical roots (input-memory roots excluded)."""
    A, _ = physical_block(system)
    z = np.linalg.eigvals(A)
    return np.log(z.astype(complex)) / system.dt


# ----------------------------------------------------------------------------------------
# symmetry: longitudinal / lateral split
# ----------------------------------------------------------------------------------------
_MIRROR_SIGN = {"r_north": 1, "r_east": -1, "r_down": 1, "rot_x": -1, "rot_y": 1, "rot_z": -1,
                "airspeed": 1, "alpha": 1, "beta": -1, "roll_rate": -1, "pitch_rate": 1, "yaw_rate": -1,
                "throttle": 1, "elevator": 1, "rudder": -1}


def mirror_partner(name: str, names: list) -> tuple:
    """(partner name, sign) of ``name`` under the mirror y -> -y (see docs/stability.md)."""
    prefix = ""
    match = re.match(r"^(c\[k(?:-\d)?\]:)(.*)$", name)
    if match:
        prefix, name = match.groups()
    if name in _MIRROR_SIGN:
        return prefix + name, _MIRROR_SIGN[name]
    if name.endswith("_left") or name.endswith("_right"):
        joint, side = name.rsplit("_", 1)
        return prefix + f"{joint}_{'right' if side == 'left' else 'left'}", 1
    match = re.match(r"^(p|lag|gamma):(\w+)\[(\d+)\]$", name)
    if match:
        kind, group, index = match.group(1), match.group(2), int(match.group(3))
        if group in ("left_wing", "right_wing"):
            other = "right_wing" if group == "left_wing" else "left_wing"
            return f"{kind}:{other}[{index}]", 1
        if group == "horizontal_tail":
            count = sum(1 for n in names if n.startswith(f"{kind}:horizontal_tail["))
            return f"{kind}:horizontal_tail[{count - 1 - index}]", 1
        if group == "carry_through":  # on the plane of symmetry: its circulation is even
            return name, 1
        # fin strips: p is even in the section alpha (symmetric section), a lagged angle and a
        # circulation odd like alpha
        return name, 1 if kind == "p" else -1
    raise ValueError(f"no mirror image known for state {name!r}")


def _symmetry_basis(names: list):
    """P (new = P old), P^-1, new names, parity (+1 symmetric / -1 antisymmetric)."""
    index = {n: i for i, n in enumerate(names)}
    size = len(names)
    rows, new_names, parity = [], [], []
    done = set()
    for i, name in enumerate(names):
        if i in done:
            continue
        partner, sign = mirror_partner(name, names)
        j = index[partner]
        done.update({i, j})
        if i == j:
            row = np.zeros(size)
            row[i] = 1.0
            rows.append(row)
            new_names.append(name)
            parity.append(sign)
            continue
        sym, anti = np.zeros(size), np.zeros(size)
        sym[i], sym[j] = 0.5, 0.5 * sign
        anti[i], anti[j] = 0.5, -0.5 * sign
        rows += [sym, anti]
        base = re.sub(r"_left$", "", name)
        if base != name:                               # wing-angle channels: sweep, sweep_diff
            new_names += [base, base + "_diff"]
        else:
            new_names += [re.sub(r"^p:", "p_sym:", name), re.sub(r"^p:", "p_anti:", name)]
        parity += [1, -1]
    P = np.array(rows)
    return P, np.linalg.inv(P), new_names, np.array(parity)


@dataclass(frozen=True)
class SymmetricSplit:
    """The system in symmetric/antisymmetric coordinates and its two subsystems."""

    longitudinal: control.StateSpace
    lateral: control.StateSpace
    coupling: float          # max |coupling block entry| / max |A entry|, 0 at a symmetric trim
    transformed: control.StateSpace


def split(system) -> SymmetricSplit:
    """Longitudinal (symmetric) and lateral (antisymmetric) subsystems, separated exactly by
    the mirror symmetry: new coordinates (a + b)/2, (a - b)/2 of every mirror pair, inputs
    ``sweep`` (both wings) / ``sweep_diff`` (left +, right -)."""
    names = state_names(system)
    inputs = list(system.input_labels)
    P, Pinv, new_names, parity = _symmetry_basis(names)
    Q, Qinv, new_inputs, in_parity = _symmetry_basis(inputs)
    A = P @ np.asarray(system.A) @ Pinv
    B = P @ np.asarray(system.B) @ Qinv
    phys = np.array([not _is_memory(n) for n in new_names])
    C = np.eye(len(new_names))[phys]
    D = np.zeros((C.shape[0], len(new_inputs)))
    outputs = [n for n, keep in zip(new_names, phys) if keep]
    whole = control.ss(A, B, C, D, system.dt, states=new_names, inputs=new_inputs, outputs=outputs)
    sym, anti = parity > 0, parity < 0
    isym, ianti = in_parity > 0, in_parity < 0
    scale = max(np.abs(A).max(), 1e-300)
    blocks = [A[np.ix_(sym, anti)], A[np.ix_(anti, sym)], B[np.ix_(sym, ianti)], B[np.ix_(anti, isym)]]
    coupling = max(float(np.abs(b).max()) if b.size else 0.0 for b in blocks) / scale

    def sub(mask, imask):
        state_list = [n for n, k in zip(new_names, mask) if k]
        out_mask = mask & phys
        return control.ss(A[np.ix_(mask, mask)], B[np.ix_(mask, imask)],
                          np.eye(int(mask.sum()))[out_mask[mask]], np.zeros((int(out_mask.sum()), int(imask.sum()))),
                          system.dt, states=state_list, inputs=[n for n, k in zip(new_inputs, imask) if k],
                          outputs=[n for n, k in zip(new_names, out_mask) if k])

    return SymmetricSplit(sub(sym, isym), sub(anti, ianti), coupling, whole)


# ----------------------------------------------------------------------------------------
# modes
# ----------------------------------------------------------------------------------------
GROUPS = {"speed": ("airspeed",), "alpha": ("alpha",), "beta": ("beta",), "roll_rate": ("roll_rate",),
          "pitch_rate": ("pitch_rate",), "yaw_rate": ("yaw_rate",), "pitch": ("rot_y",),
          "bank_heading": ("rot_x", "rot_z"), "position": POSITION_NAMES}
LONGITUDINAL_GROUPS = ("speed", "alpha", "pitch_rate", "pitch")
LATERAL_GROUPS = ("beta", "roll_rate", "yaw_rate", "bank_heading")
MODE_ORDER = ("short period", "phugoid", "roll subsidence", "spiral", "Dutch roll", "neutral", "aerodynamic lag")


def _group_of(name: str) -> str:
    for group, members in GROUPS.items():
        if name in members:
            return group
    return "gk" if name.startswith(("p", "lag", "gamma")) and ":" in name else "other"


@dataclass(frozen=True)
class Mode:
    """One root (one of a conjugate pair) of the physical block, classified by its shape."""

    name: str
    s: complex                       # continuous-time root log(z) / h (1/s)
    z: complex                       # discrete root
    wn: float                        # |s| (rad/s)
    zeta: float                      # -Re(s) / |s|
    period_s: float | None           # 2 pi / |Im s| (None for a real root)
    time_to_half_or_double_s: float | None   # ln 2 / |Re s| (None for a neutral root)
    shape: dict = field(repr=False)  # state -> complex, scaled by nominal magnitudes, max |.| = 1
    participation: dict = field(repr=False)  # group -> participation factor share (sums to 1)

    @property
    def stable(self) -> bool:
        return self.s.real < 0

    def summary(self) -> dict:
        return {"name": self.name, "s": [self.s.real, self.s.imag], "wn": self.wn, "zeta": self.zeta,
                "period_s": self.period_s, "time_to_half_or_double_s": self.time_to_half_or_double_s,
                "participation": {k: round(v, 6) for k, v in self.participation.items()}}


def _classify(z, part: dict) -> str:
    if abs(z - 1) < NEUTRAL_TOL:
        return "neutral"
    if part.get("gk", 0.0) > 0.5:
        return "aerodynamic lag"
    lon = sum(part.get(g, 0.0) for g in LONGITUDINAL_GROUPS)
    lat = sum(part.get(g, 0.0) for g in LATERAL_GROUPS)
    complex_root = abs(np.imag(z)) > 1e-12
    if lon >= lat:
        sp = part.get("alpha", 0.0) + part.get("pitch_rate", 0.0)
        ph = part.get("speed", 0.0) + part.get("pitch", 0.0)
        return "short period" if sp >= ph else "phugoid"
    if complex_root:
        return "Dutch roll"
    return "roll subsidence" if part.get("roll_rate", 0.0) >= part.get("bank_heading", 0.0) else "spiral"


def modes(system) -> list:
    """Classified modes of a system from :func:`linearise` or :func:`split` (one per conjugate
    pair, input-memory roots excluded), ordered by MODE_ORDER then by |s|.

    Classification by participation factors |w_ik v_ki| (left/right eigenvectors) summed
    over state groups -- never by the ordering of the eigenvalues.  The participation
    factors are invariant under the scaling of the states; ``shape`` is the eigenvector of
    the states scaled by nominal magnitudes (1 m/s, 1 deg, 1 deg/s, 0.1 for p).
    """
    A, names = physical_block(system)
    h = system.dt
    z, right = np.linalg.eig(A)
    left = np.linalg.inv(right)                         # rows: left eigenvectors, w_i v_i = 1
    groups = [_group_of(n) for n in names]
    scale = np.array([nominal_magnitude(n) for n in names])
    out = []
    for i in np.flatnonzero(np.imag(z) >= -1e-12 * np.maximum(1, np.abs(z))):
        if np.imag(z[i]) < 0:
            continue
        factors = np.abs(left[i] * right[:, i])
        factors = factors / factors.sum()
        part = {}
        for g, f in zip(groups, factors):
            part[g] = part.get(g, 0.0) + float(f)
        s = complex(np.log(complex(z[i])) / h)
        shape_vec = right[:, i] / scale
        shape_vec = shape_vec / shape_vec[np.argmax(np.abs(shape_vec))]
        name = _classify(z[i], part)
        wn = abs(s)
        period = 2 * math.pi / abs(s.imag) if abs(s.imag) > 1e-9 else None
        t2 = math.log(2) / abs(s.real) if abs(s.real) > 1e-9 and name != "neutral" else None
        out.append(Mode(name=name, s=s, z=complex(z[i]), wn=wn, zeta=-s.real / wn if wn > 0 else 1.0,
                        period_s=period, time_to_half_or_double_s=t2,
                        shape=dict(zip(names, shape_vec)), participation=part))
    out.sort(key=lambda m: (MODE_ORDER.index(m.name), abs(m.s)))
    return out


def find_mode(mode_list, name: str) -> Mode:
    """The mode called ``name`` (the slowest if several share it); KeyError if absent."""
    found = [m for m in mode_list if m.name == name]
    if not found:
        raise KeyError(f"no {name} mode; modes are {', '.join(sorted({m.name for m in mode_list}))}")
    return found[0]


# ----------------------------------------------------------------------------------------
# static margin
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StaticMargin:
    """Stick-fixed static margin from the trim's pitching-moment derivative.

    neutral point x_np: the point (at the centre of mass's height) about which dM/dalpha = 0
    at constant airspeed, attitude and controls, GK states at p0(alpha);
    static_margin = (x_cg - x_np) / mac (positive: stable).  None where dZ/dalpha ~ 0.
    """

    static_margin: float | None
    neutral_point_x_m: float | None
    centre_of_mass_x_m: float
    mac_m: float
    dM_dalpha: float             # pitching moment about the centre of mass (N m / rad)
    dZ_dalpha: float             # body-z force (N / rad)

    def summary(self) -> dict:
        return dict(self.__dict__)


def mean_aerodynamic_chord(aircraft: Aircraft) -> float:
    wing = aircraft.config.wing
    cr, ct = wing.root_chord_m, wing.tip_chord_m
    return 2.0 / 3.0 * (cr * cr + cr * ct + ct * ct) / (cr + ct)


@per_aircraft
def _derivative_function(aircraft: Aircraft) -> ca.Function:
    """Function (x_ref, c) -> d(X, Z, M_cg)/d(alpha, q, V) at the trim (built once per aircraft)."""
    layout = aircraft.state_layout
    d = ca.MX.sym("d", 3)                       # d_alpha, d_q, d_V
    x_ref = ca.MX.sym("x_ref", layout.size)
    c = ca.MX.sym("c", CONTROLS.size)
    q = x_ref[layout.q]
    wind = _wind_angles(q, x_ref[layout.v], ca)
    alpha, V = wind[1] + d[0], wind[0] + d[2]
    vb_new = V * ca.vertcat(ca.cos(alpha), 0, ca.sin(alpha))
    x13 = ca.vertcat(x_ref[layout.r], q, quat.rotate(q, vb_new), 0, d[1], 0)
    if layout.n_gk:
        x = ca.vertcat(x13, aircraft.p0_of_interval(ca.vertcat(x13, ca.MX.zeros(layout.n_gk)), c, c))
    else:
        x = x13
    out = aircraft.interval(x=x, c_prev=c, c=c)
    force, torque = out["force_body"], out["torque_body"]
    com = aircraft.centre_of_mass_body(c[CONTROLS.angles])
    moment_cg = torque[1] - (com[2] * force[0] - com[0] * force[2])
    jac = ca.jacobian(ca.vertcat(force[0], force[2], moment_cg), d)
    jac = ca.substitute(jac, d, ca.MX.zeros(3))
    return ca.Function("trim_load_derivatives", [x_ref, c], [jac, com])


def moment_derivatives(aircraft: Aircraft, op: OperatingPoint) -> dict:
    """Quasi-steady longitudinal derivatives at the trim (exact AD of the interval loads,
    GK states at p0, controls and attitude fixed): body force X, Z (N) and pitching moment M
    about the centre of mass (N m) with respect to alpha (rad), pitch rate q (rad/s) and
    airspeed V (m/s); keys like ``"M_alpha"``, ``"Z_V"``."""
    jac, com = (np.array(v, float) for v in _derivative_function(aircraft)(op.state, op.control))
    com = com.ravel()
    out = {}
    for row, name in enumerate(("X", "Z", "M")):
        for col, wrt in enumerate(("alpha", "q", "V")):
            out[f"{name}_{wrt}"] = float(jac[row, col])
    out["centre_of_mass_x_m"], out["centre_of_mass_z_m"] = float(com[0]), float(com[2])
    return out


def static_margin(aircraft: Aircraft, op: OperatingPoint) -> StaticMargin:
    """Static margin and neutral point from :func:`moment_derivatives` (see StaticMargin)."""
    der = moment_derivatives(aircraft, op)
    x_cg, z_cg = der["centre_of_mass_x_m"], der["centre_of_mass_z_m"]
    dFx, dFz, dM_cg = der["X_alpha"], der["Z_alpha"], der["M_alpha"]
    mac = mean_aerodynamic_chord(aircraft)
    if abs(dFz) < 1e-9:
        return StaticMargin(None, None, x_cg, mac, dM_cg, dFz)
    # about P = (x, 0, z_cg): dM_P = dM_cg + (x - x_cg) dFz = 0
    x_np = x_cg - dM_cg / dFz
    return StaticMargin(float((x_cg - x_np) / mac), float(x_np), x_cg, mac, dM_cg, dFz)


# ----------------------------------------------------------------------------------------
# nonlinear histories in the linear coordinates, and fitted modes
# ----------------------------------------------------------------------------------------
def chart_history(aircraft: Aircraft, op: OperatingPoint, states, position: bool = False) -> np.ndarray:
    """States x_0..x_N of a simulated history as chart deviations from the trim (rows), in the
    order of :func:`linearise`'s physical states; the trim position advances by h v* per step."""
    states = np.atleast_2d(np.asarray(states, float))
    n_p = aircraft.state_layout.n_gk
    out = []
    ref = op.state.copy()
    for k, x in enumerate(states):
        ref[_R] = op.state[_R] + k * aircraft.h * op.state[_V]
        out.append(to_chart(x, ref, n_p))
    out = np.array(out)
    return out if position else out[:, CHART_POSITION.stop:]


def state_from_chart(aircraft: Aircraft, op: OperatingPoint, deviation: dict) -> np.ndarray:
    """Step state at the chart deviation ``deviation`` (name -> value, e.g. {"rot_y": 0.01})."""
    names = chart_names(aircraft)
    xi = np.zeros(len(names))
    for name, value in deviation.items():
        if name not in names:
            raise ValueError(f"unknown chart coordinate {name!r}; known: {', '.join(names[:CHART_P_START])}, p:<strip>")
        xi[names.index(name)] = value
    return np.array(from_chart(ca.DM(xi), ca.DM(op.state), aircraft.state_layout.n_gk), float).ravel()
