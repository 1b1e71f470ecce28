"""Discrete LQR: Bryson weights, the backward Riccati recursion (time-varying gains) and the
infinite-horizon solution (docs/tracking.md).

Per controller period j the cost is z_j' Q z_j + u_j' R u_j + 2 z_j' N u_j for the linear
system z_{j+1} = A_j z_j + B_j u_j, with u_j = -K_j z_j.  Backward from P_N:

    K_j = (R + B_j' P_{j+1} B_j)^-1 (B_j' P_{j+1} A_j + N')
    P_j = Q + A_j' P_{j+1} A_j - (A_j' P_{j+1} B_j + N) K_j

(the sign convention of ``control.dlqr``: u = -K z).  The infinite-horizon P solves the discrete
algebraic Riccati equation (``scipy.linalg.solve_discrete_are``).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import scipy.linalg

__all__ = ["TrackingWeights", "check_weights", "riccati_recursion", "infinite_horizon"]


@dataclass(frozen=True)
class TrackingWeights:
    """Bryson's rule: each tracked coordinate weighted 1 / tolerance^2, each input channel
    1 / (control_fraction x half its range)^2 and each wing-angle rate 1 / (rate_fraction x its
    rate limit)^2 (SI; ``_deg`` in degrees).  Defaults: the cobra's terminal tolerances
    (pitch 3 deg, flight path 3 deg, speed 1.5 m/s, pitch rate 0.05 rad/s)."""

    altitude_m: float = 1.0
    attitude_deg: float = 3.0            # rot_x, rot_y, rot_z of the tangent chart
    airspeed_m_s: float = 1.5
    alpha_deg: float = 3.0
    beta_deg: float = 3.0
    body_rate_deg_s: float = math.degrees(0.05)
    separation: float = 1.0              # GK separation p (dimensionless)
    #: share of a control's half range per tolerance-sized error.  Cheap surfaces and throttle
    #: (the saturation, with anti-windup, bounds them) make the law correct with the elevator and
    #: throttle rather than with the wing joints, whose large corrections stall the wing at high
    #: alpha (docs/tracking.md, "Weights and gains")
    control_fraction: float = 4.0
    rate_fraction: float = 1.0           # share of a wing joint's rate limit
    #: along a reference, the ranges are its headroom to the limits (a channel at a limit is
    #: weighted out), floored at this share of the full range
    headroom: bool = True
    headroom_floor: float = 0.05

    def __post_init__(self):
        for name, value in asdict(self).items():
            if name == "headroom":
                continue
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"TrackingWeights.{name} must be a positive tolerance (Bryson weight "
                                 f"1/{name}^2), got {value!r}")

    @classmethod
    def from_cobra_spec(cls, spec, **overrides) -> "TrackingWeights":
        """Tolerances from a CobraSpec's terminal tolerances (pitch, flight path, speed, pitch rate)."""
        values = dict(attitude_deg=spec.final_pitch_tol_deg, alpha_deg=spec.final_path_tol_deg,
                      beta_deg=spec.final_path_tol_deg, airspeed_m_s=spec.final_speed_tol_m_s,
                      body_rate_deg_s=math.degrees(spec.final_pitch_rate_tol))
        values.update(overrides)
        return cls(**values)

    def as_dict(self) -> dict:
        return asdict(self)


def check_weights(Q, R, N=None) -> tuple:
    """(Q, R, N) as float arrays, 2-d or stacked 3-d (one per period): Q symmetric with
    [[Q, N], [N', R]] positive semidefinite and R positive definite; ValueError naming the
    matrix and the period (a negative weight) otherwise."""
    Q, R = np.asarray(Q, float), np.asarray(R, float)
    N = np.zeros(Q.shape[:-1] + R.shape[-1:]) if N is None else np.asarray(N, float)
    Qs, Rs, Ns = (np.broadcast_to(w, (1,) + w.shape) if w.ndim == 2 else w for w in (Q, R, N))
    count = max(len(Qs), len(Rs), len(Ns))
    Qs, Rs, Ns = (np.broadcast_to(w, (count,) + w.shape[1:]) for w in (Qs, Rs, Ns))
    for name, matrix in (("Q", Qs), ("R", Rs)):
        if matrix.shape[1] != matrix.shape[2] or not np.all(np.isfinite(matrix)):
            raise ValueError(f"{name} must be a finite square matrix, got shape {matrix.shape[1:]}")
        if not np.allclose(matrix, matrix.transpose(0, 2, 1), rtol=1e-12, atol=0):
            raise ValueError(f"{name} must be symmetric")
    if Ns.shape[1:] != (Qs.shape[1], Rs.shape[1]):
        raise ValueError(f"N must be {Qs.shape[1]} x {Rs.shape[1]}, got {Ns.shape[1:]}")
    joint = np.concatenate([np.concatenate([Qs, Ns], axis=2),
                            np.concatenate([Ns.transpose(0, 2, 1), Rs], axis=2)], axis=1)
    scale = np.maximum(np.abs(joint).max(axis=(1, 2)), 1e-300)
    lowest = np.linalg.eigvalsh(joint).min(axis=1)
    bad = np.flatnonzero(lowest < -1e-12 * scale)
    if bad.size:
        j = int(bad[0])
        diagonal = np.flatnonzero(np.diagonal(joint[j]) < 0)
        where = f" (negative weight on diagonal entry {int(diagonal[0])})" if diagonal.size else ""
        period = f" at period {j}" if count > 1 else ""
        raise ValueError(f"the weights [[Q, N], [N', R]] are not positive semidefinite{period}: eigenvalue "
                         f"{lowest[j]:.3g}{where}")
    if np.linalg.eigvalsh(Rs).min() <= 0:
        raise ValueError("R must be positive definite (every input needs a positive weight)")
    return Q, R, N


def riccati_recursion(A, B, Q, R, N, P_terminal) -> tuple:
    """(K, P_0): gains K (n_periods, m, n) of the backward recursion above for the sequences A
    (n_periods, n, n), B (n_periods, n, m), from P_N = ``P_terminal``; Q, R, N constant (2-d) or
    per period (3-d, first axis n_periods)."""
    A, B = np.asarray(A, float), np.asarray(B, float)
    if A.ndim != 3 or B.ndim != 3 or A.shape[0] != B.shape[0]:
        raise ValueError(f"A and B must be (n_periods, n, n) and (n_periods, n, m), got {A.shape}, {B.shape}")
    J, n, m = B.shape
    Q, R, N = check_weights(Q, R, np.zeros((n, m)) if N is None else N)
    per_period = [w if w.ndim == 3 else np.broadcast_to(w, (J,) + w.shape) for w in (Q, R, N)]
    for w in per_period:
        if w.shape[0] != J:
            raise ValueError(f"per-period weights must have {J} periods, got {w.shape[0]}")
    P = np.asarray(P_terminal, float)
    gains = np.zeros((J, m, n))
    for j in range(J - 1, -1, -1):
        Qj, Rj, Nj = (w[j] for w in per_period)
        Aj, Bj = A[j], B[j]
        PB = P @ Bj
        gains[j] = np.linalg.solve(Rj + Bj.T @ PB, PB.T @ Aj + Nj.T)
        P = Qj + Aj.T @ P @ Aj - (Aj.T @ PB + Nj) @ gains[j]
        P = 0.5 * (P + P.T)
    return gains, P


def infinite_horizon(A, B, Q, R, N=None) -> tuple:
    """(K, P) of the time-invariant LQR: P the stabilising solution of the discrete algebraic
    Riccati equation, K = (R + B' P B)^-1 (B' P A + N')."""
    Q, R, N = check_weights(Q, R, N)
    A, B = np.asarray(A, float), np.asarray(B, float)
    P = scipy.linalg.solve_discrete_are(A, B, Q, R, s=N)
    P = 0.5 * (P + P.T)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A + N.T)
    return K, P
