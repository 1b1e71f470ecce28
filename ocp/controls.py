"""Control parametrisation of a transcription: channels, their coefficients and interpolants.

Controls live on the step nodes -1..K+1 of N intervals of M steps (K = N M, step h) and are
parametrised per interval by *channels* (:class:`ControlChannel`):

* ``linear``: node values u_i at the interval nodes t = i M h, piecewise linear between them
  (rate (u_{i+1} - u_i) / (M h) on interval i, bounded by linear rows when the channel has
  finite rate bounds);
* ``hermite``: value a_i and rate a'_i at the interval nodes, the cubic Hermite interpolant
  in between, whose exact derivative is written into the channel's rate entries.

The control coefficients u (per channel its N+1 values, then for hermite its N+1 rates) give
the reduced node controls v (channel values and rates) as vec(V) = Q u, and the full controls
c = base + P v: a channel may drive several control entries, entries no channel drives keep the
``base_control`` value.  Outside the horizon values are held, with rate 0 (as the simulator's
Hermite schedules).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import casadi as ca
import numpy as np
import scipy.sparse as sps

from .kernels import csc_dm

__all__ = ["CHANNEL_KINDS", "ControlChannel", "ControlParametrisation", "hermite_weights"]

CHANNEL_KINDS = ("linear", "hermite")


@dataclass(frozen=True)
class ControlChannel:
    """One parametrised control: ``targets`` entries of the control vector get its value,
    ``rate_targets`` (hermite only) its time derivative.  Bounds hold at every time (hermite:
    by linear rows on the Bezier control points, since the cubic can overshoot its node values);
    ``rate_lower``/``rate_upper`` bound the rate of either kind (linear: one row per interval,
    :meth:`ControlParametrisation.bound_rows`; infinite bounds add no rows)."""

    name: str
    targets: tuple
    lower: float = -math.inf
    upper: float = math.inf
    nominal: float = 1.0
    kind: str = "linear"
    rate_targets: tuple = ()
    rate_lower: float = -math.inf
    rate_upper: float = math.inf
    rate_nominal: float = 1.0

    def __post_init__(self):
        if self.kind not in CHANNEL_KINDS:
            raise ValueError(f"channel {self.name!r}: kind must be one of {CHANNEL_KINDS}, got {self.kind!r}")
        if self.rate_targets and self.kind != "hermite":
            raise ValueError(f"channel {self.name!r}: rate targets need kind='hermite'")
        if not self.lower <= self.upper or not self.rate_lower <= self.rate_upper:
            raise ValueError(f"channel {self.name!r}: lower bound above upper bound")
        if not (self.nominal > 0 and self.rate_nominal > 0):
            raise ValueError(f"channel {self.name!r}: nominal values must be positive")

    @property
    def hermite(self) -> bool:
        return self.kind == "hermite"


def hermite_weights(s: np.ndarray, duration: float):
    """Cubic Hermite basis on [0, 1] scaled to an interval of ``duration``:
    value = w0 a_0 + w1 a'_0 + w2 a_1 + w3 a'_1 and its time derivative (columns of two arrays)."""
    s = np.asarray(s, float)
    value = np.column_stack([2 * s**3 - 3 * s**2 + 1, (s**3 - 2 * s**2 + s) * duration,
                             -2 * s**3 + 3 * s**2, (s**3 - s**2) * duration])
    rate = np.column_stack([(6 * s**2 - 6 * s) / duration, 3 * s**2 - 4 * s + 1,
                            (-6 * s**2 + 6 * s) / duration, 3 * s**2 - 2 * s])
    return value, rate


class ControlParametrisation:
    """The channels of a horizon of ``n_intervals`` x ``steps_per_interval`` steps of size ``h``:
    coefficient slices (``slices``, ``n_coefficients``), the reduced node controls (``n_v`` per
    node, vec(V) = ``Q`` u) and the full controls c = ``base_reduced`` + ``P`` v."""

    def __init__(self, channels: Sequence[ControlChannel], base_control, n_intervals: int,
                 steps_per_interval: int, h: float):
        self.channels = tuple(channels)
        names = [c.name for c in self.channels]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate channel names in {names}")
        self.N, self.M, self.h = int(n_intervals), int(steps_per_interval), float(h)
        self.K = self.N * self.M
        self.base_control = np.asarray(base_control, float).ravel()
        n_c = self.base_control.size
        for channel in self.channels:
            for index in tuple(channel.targets) + tuple(channel.rate_targets):
                if not 0 <= index < n_c:
                    raise ValueError(f"channel {channel.name!r}: control index {index} outside 0..{n_c - 1}")
        # reduced node controls v (channel values and rates) and c = base + P v
        self.slots = []   # (channel, 'value'|'rate')
        for channel in self.channels:
            self.slots.append((channel, "value"))
            if channel.hermite:
                self.slots.append((channel, "rate"))
        self.n_v = len(self.slots)
        P = np.zeros((n_c, self.n_v))
        for j, (channel, what) in enumerate(self.slots):
            for index in (channel.targets if what == "value" else channel.rate_targets):
                P[index, j] = 1.0
        base = self.base_control.copy()
        base[np.any(P != 0, axis=1)] = 0.0
        self.P, self.base_reduced = P, base
        # coefficients u: per channel values (N+1) [and rates (N+1)]
        self.slices = {}
        offset = 0
        for channel in self.channels:
            n = 2 * (self.N + 1) if channel.hermite else self.N + 1
            self.slices[channel.name] = slice(offset, offset + n)
            offset += n
        self.n_coefficients = offset
        self.Q = self._node_matrix()   # vec(V) = Q u, V[:, j] the reduced control at node j - 1

    # -- construction ---------------------------------------------------------------------
    def _interpolation_matrices(self):
        """Values at nodes -1..K+1 from the coefficients: {hermite: (K+3) x n} for values,
        and the Hermite rates; outside the horizon values are held, rates 0."""
        N, M, K, T = self.N, self.M, self.K, self.h * self.M
        s = np.arange(M) / M
        hv, hr = hermite_weights(s, T)
        lin_v = sps.lil_matrix((K + 3, N + 1))
        her_v = sps.lil_matrix((K + 3, 2 * (N + 1))); her_r = sps.lil_matrix((K + 3, 2 * (N + 1)))
        for i in range(N):   # building only: one row block per interval
            cols = [i, N + 1 + i, i + 1, N + 2 + i]
            for m in range(M):
                row = 1 + i * M + m
                lin_v[row, i], lin_v[row, i + 1] = 1 - s[m], s[m]
                for col, wv, wr in zip(cols, hv[m], hr[m]):
                    her_v[row, col] += wv
                    her_r[row, col] += wr
        for matrix in (lin_v, her_v):
            matrix[0, 0] = 1.0                        # node -1 held at node 0
            matrix[K + 1, N] = matrix[K + 2, N] = 1.0  # node K, and K+1 held at it
        her_r[K + 1, 2 * N + 1] = 1.0
        return {False: lin_v.tocsr(), True: her_v.tocsr()}, {True: her_r.tocsr()}

    def _node_matrix(self) -> sps.csr_matrix:
        """Q ((K+3) n_v x n_coefficients): the slot rows of every node, column-major in nodes."""
        phi_value, phi_rate = self._interpolation_matrices()
        blocks = []
        for channel, what in self.slots:
            sl = self.slices[channel.name]
            weights = (phi_value if what == "value" else phi_rate)[channel.hermite]
            block = sps.lil_matrix((self.K + 3, self.n_coefficients))
            block[:, sl] = weights
            blocks.append(block.tocsr())
        Q = sps.lil_matrix(((self.K + 3) * self.n_v, self.n_coefficients))
        node_rows = np.arange(self.K + 3) * self.n_v
        for j, block in enumerate(blocks):
            Q[node_rows + j, :] = block
        return Q.tocsr()

    def rate_slice(self, channel: ControlChannel) -> slice:
        """The rate coefficients of a hermite channel inside u."""
        sl = self.slices[channel.name]
        return slice(sl.start + self.N + 1, sl.stop)

    def nominal(self) -> np.ndarray:
        """Nominal magnitudes of the coefficients (the variables' scaling)."""
        u_nominal = np.zeros(self.n_coefficients)
        for channel in self.channels:
            u_nominal[self.slices[channel.name]] = channel.nominal
            if channel.hermite:
                u_nominal[self.rate_slice(channel)] = channel.rate_nominal
        return u_nominal

    def bounds(self, fix_initial: bool = False) -> tuple:
        """(lower, upper) of the coefficients; ``fix_initial``: node 0 fixed to ``base_control``."""
        u_lo, u_hi = np.full(self.n_coefficients, -np.inf), np.full(self.n_coefficients, np.inf)
        for channel in self.channels:
            sl = self.slices[channel.name]
            u_lo[sl], u_hi[sl] = channel.lower, channel.upper
            if channel.hermite:
                rs = self.rate_slice(channel)
                u_lo[rs], u_hi[rs] = channel.rate_lower, channel.rate_upper
        if fix_initial:
            for channel in self.channels:
                sl = self.slices[channel.name]
                value = self.base_control[channel.targets[0]]
                u_lo[sl.start] = u_hi[sl.start] = value
                if channel.hermite:
                    rate = self.base_control[channel.rate_targets[0]] if channel.rate_targets else 0.0
                    u_lo[sl.start + self.N + 1] = u_hi[sl.start + self.N + 1] = rate
        return u_lo, u_hi

    def bound_rows(self, channel: ControlChannel) -> list:
        """Linear rows bounding a channel at every time: (name, {coefficient: weight}, lower,
        upper, nominal).  Rows of infinite bounds are left out."""
        return self._hermite_rows(channel) if channel.hermite else self._linear_rate_rows(channel)

    def _linear_rate_rows(self, channel: ControlChannel) -> list:
        """The rate of a linear channel on interval i, (u_{i+1} - u_i) / T (T = M h), within
        [rate_lower, rate_upper]: one row per interval, the first from node 0 (the trim control
        when fixed; before the horizon the value is held) to node 1.  Row i divided by the rate
        nominal like the hermite channels' rate rows."""
        if not (np.isfinite(channel.rate_lower) or np.isfinite(channel.rate_upper)):
            return []
        T, start = self.M * self.h, self.slices[channel.name].start
        return [(f"control[{channel.name} rate, interval {i}]", {start + i + 1: 1 / T, start + i: -1 / T},
                 channel.rate_lower, channel.rate_upper, channel.rate_nominal) for i in range(self.N)]

    def _hermite_rows(self, channel: ControlChannel) -> list:
        """The rows of a hermite channel.  On interval i the cubic's Bezier control points are a_i,
        a_i + T a'_i / 3, a_{i+1} - T a'_{i+1} / 3, a_{i+1}, and its rate's are a'_i,
        3 (a_{i+1} - a_i) / T - a'_i - a'_{i+1}, a'_{i+1}; a curve lies in the convex hull of its
        control points, so bounding the inner ones bounds the angle and the rate at every time."""
        T, N = self.M * self.h, self.N
        sl = self.slices[channel.name]
        value_col = lambda i: sl.start + i            # noqa: E731
        rate_col = lambda i: sl.start + N + 1 + i      # noqa: E731
        rows = []
        for i in range(N):   # building only: three rows per interval
            rows.append((f"control[{channel.name}, interval {i}, first inner point]",
                         {value_col(i): 1.0, rate_col(i): T / 3}, channel.lower, channel.upper, channel.nominal))
            rows.append((f"control[{channel.name}, interval {i}, second inner point]",
                         {value_col(i + 1): 1.0, rate_col(i + 1): -T / 3}, channel.lower, channel.upper,
                         channel.nominal))
            rows.append((f"control[{channel.name} rate, interval {i}, inner point]",
                         {value_col(i + 1): 3 / T, value_col(i): -3 / T, rate_col(i): -1.0, rate_col(i + 1): -1.0},
                         channel.rate_lower, channel.rate_upper, channel.rate_nominal))
        return [r for r in rows if np.isfinite(r[2]) or np.isfinite(r[3])]

    # -- symbolic ---------------------------------------------------------------------------
    def symbolic(self, u):
        """(C, values, rates) of the coefficient symbols u: full node controls n_c x (K+3) and
        per channel its node values and rates (None for linear channels)."""
        V = ca.reshape(ca.mtimes(csc_dm(self.Q), u), self.n_v, self.K + 3)
        C = ca.repmat(ca.DM(self.base_reduced), 1, self.K + 3) + ca.mtimes(ca.DM(self.P), V)
        values, rates = {}, {}
        for channel in self.channels:
            sl = self.slices[channel.name]
            values[channel.name] = u[sl.start:sl.start + self.N + 1]
            rates[channel.name] = u[sl.start + self.N + 1:sl.stop] if channel.hermite else None
        return C, values, rates

    def full_control(self, v):
        """c = base + P v of a reduced node control v (symbolic)."""
        return ca.DM(self.base_reduced) + ca.mtimes(ca.DM(self.P), v)

    def node_rows(self, node: int) -> sps.csr_matrix:
        """Rows of Q of the reduced control at step node ``node`` (-1..K+1)."""
        return self.Q[(node + 1) * self.n_v:(node + 2) * self.n_v]

    # -- numeric ----------------------------------------------------------------------------
    def coefficients_from_channels(self, values: dict, rates: dict | None = None) -> np.ndarray:
        """u from channel node values {name: (N+1,)} (and rates for hermite channels; default 0)."""
        u = np.zeros(self.n_coefficients)
        for channel in self.channels:
            sl = self.slices[channel.name]
            value = np.broadcast_to(np.asarray(values.get(channel.name, self.base_control[channel.targets[0]]),
                                               float), self.N + 1)
            u[sl.start:sl.start + self.N + 1] = value
            if channel.hermite:
                rate = 0.0 if rates is None else rates.get(channel.name, 0.0)
                u[sl.start + self.N + 1:sl.stop] = np.broadcast_to(np.asarray(rate, float), self.N + 1)
        return u

    def node_controls(self, control_coefficients) -> np.ndarray:
        """Full controls at nodes -1..K+1, array (K+3, n_c)."""
        V = (self.Q @ np.asarray(control_coefficients, float)).reshape(self.K + 3, self.n_v)
        return self.base_reduced[None, :] + V @ self.P.T

    def controls_at(self, control_coefficients, times) -> np.ndarray:
        """Full controls (len(times), n_c) of the same interpolants at arbitrary times (s; held,
        rate 0, outside [0, K h]): the designed controls sampled for a finer step."""
        t_raw = np.asarray(times, float).ravel()
        outside = (t_raw < 0.0) | (t_raw > self.K * self.h)
        t = np.clip(t_raw, 0.0, self.K * self.h)
        T = self.M * self.h
        i = np.minimum((t / T).astype(int), self.N - 1)
        s = np.clip(t / T - i, 0.0, 1.0)
        hv, hr = hermite_weights(s, T)
        values, rates = self.channels_of(control_coefficients)
        reduced = np.zeros((t.size, self.n_v))
        j = 0
        for channel in self.channels:
            a = values[channel.name]
            if channel.hermite:
                b = rates[channel.name]
                basis = np.column_stack([a[i], b[i], a[i + 1], b[i + 1]])
                reduced[:, j] = np.sum(hv * basis, axis=1)
                reduced[:, j + 1] = np.where(outside, 0.0, np.sum(hr * basis, axis=1))
                j += 2
            else:
                reduced[:, j] = (1 - s) * a[i] + s * a[i + 1]
                j += 1
        return self.base_reduced[None, :] + reduced @ self.P.T

    def channels_of(self, control_coefficients):
        """({name: node values (N+1,)}, {name: node rates or None}) of the coefficients."""
        u = np.asarray(control_coefficients)
        values, rates = {}, {}
        for channel in self.channels:
            sl = self.slices[channel.name]
            values[channel.name] = u[sl.start:sl.start + self.N + 1].copy()
            rates[channel.name] = u[sl.start + self.N + 1:sl.stop].copy() if channel.hermite else None
        return values, rates
