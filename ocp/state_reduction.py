"""The part of the aircraft state a transcription carries (docs/ocp.md, "Symmetric flight").

An asymmetric problem carries every state.  In symmetric flight (mirror-symmetric controls from
a symmetric state) the lateral states (r_east, q1, q3, v_east, omega_x, omega_z) are exactly 0
and every aerodynamic state of a strip (the GK separation p, the unsteady lifting line's
circulation Gamma) equals its mirror image's (the right wing's strip i the left wing's strip i,
the horizontal tail's strip n-1-i its strip i: :func:`~gkflight.ocp.stability.mirror_partner`),
so the transcription carries neither: of each mirror pair the first in the state (left wing,
the tail's port half), and the states that are their own image and even (the fin's p, the
carry-through's Gamma).  The fin's circulations are their own image and odd (they flip sign in the
mirror), so they vanish in symmetric flight like the lateral states (:func:`odd_states`).
:func:`state_embedding` rebuilds the aircraft state: the lateral entries and the odd ones 0, each
mirror duplicate a copy of its image, so the full state is that of the symmetric flight.

Design files saved before the mirror duplicates were dropped carry every p: :func:`saved_layout`
tells their layout by the state count, :func:`picked_columns` and :func:`fold_matrix` map their
states and multipliers onto today's carried state (a duplicate's defect row is its image's in
symmetric flight, so their multipliers add).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .stability import mirror_partner

__all__ = ["FIXED_POINT_ROW", "LATERAL_STATES", "carried_states", "embed_states", "fold_matrix", "n_carried_rigid",
           "odd_states", "picked_columns", "saved_layout", "separation_mirrors", "state_embedding", "state_sources"]

LATERAL_STATES = ("r_east", "q1", "q3", "v_east", "omega_x", "omega_z")
#: the trimmed finish's fixed-point rows: this + the fixed-point output's name (a carried state's)
FIXED_POINT_ROW = "trim_fixed_point."


def separation_mirrors(layout) -> dict:
    """{index of a mirror duplicate: index of its image}: of each mirror pair of aerodynamic states
    (GK p, circulations Gamma), the later in the state maps to the earlier (a state that is its own
    image, the fin's p and Gamma and the carry-through's Gamma: none)."""
    names = list(layout.names)
    out = {}
    for i in _paired(layout):
        partner, _ = mirror_partner(names[i], names)
        j = names.index(partner)
        if j < i:
            out[i] = j
    return out


def odd_states(layout) -> tuple:
    """Indices of the aerodynamic states that are their own mirror image with a sign flip (the fin's
    circulations): 0 in symmetric flight, like the lateral states."""
    names = list(layout.names)
    return tuple(i for i in _paired(layout) if mirror_partner(names[i], names) == (names[i], -1))


def _paired(layout) -> tuple:
    """The aerodynamic states the mirror maps strip by strip: p and Gamma (a lagged angle is not reduced)."""
    return tuple(range(layout.p.start, layout.p.stop)) + tuple(range(layout.gamma.start, layout.gamma.stop))


def carried_states(layout, lateral: bool = True, mirror: bool = True) -> tuple:
    """Indices of the aircraft state a transcription carries: every state (``lateral``), else
    the longitudinal ones (the lateral states and the odd circulations, :func:`odd_states`, are 0)
    and (``mirror``) of the aerodynamic states only one of each mirror pair."""
    if lateral:
        return tuple(range(layout.size))
    dropped = ({layout.index(name) for name in LATERAL_STATES} | set(odd_states(layout))
               | (set(separation_mirrors(layout)) if mirror else set()))
    return tuple(i for i in range(layout.size) if i not in dropped)


def state_sources(layout, kept) -> tuple:
    """For every aircraft state its entry in the carried state of ``kept`` (a dropped mirror
    duplicate: its image's entry), None where the state is 0 (the lateral and odd states)."""
    slot = {i: j for j, i in enumerate(kept)}
    mirrors = separation_mirrors(layout)
    return tuple(slot[i] if i in slot else slot.get(mirrors.get(i)) for i in range(layout.size))


def state_embedding(layout, kept):
    """x -> the aircraft state (SX or MX) of a carried state of ``kept`` (:func:`state_sources`)."""
    sources = state_sources(layout, kept)
    if sources == tuple(range(layout.size)):
        return lambda x: x
    return lambda x: ca.vertcat(*[0 if j is None else x[j] for j in sources])


def embed_states(layout, kept, states) -> np.ndarray:
    """Aircraft states (n, layout.size) of carried states (n, len(kept)) (:func:`state_sources`)."""
    states = np.atleast_2d(np.asarray(states, float))
    sources = state_sources(layout, kept)
    full = np.zeros((states.shape[0], layout.size))
    columns = [i for i, j in enumerate(sources) if j is not None]
    full[:, columns] = states[:, [sources[i] for i in columns]]
    return full


def n_carried_rigid(layout, kept) -> int:
    """How many of the carried states are rigid-body states (they come first, the GK states follow)."""
    return sum(1 for i in kept if i < layout.p.start)


def saved_layout(layout, n_columns: int):
    """The carried states of a saved design of ``n_columns`` states a step: today's symmetric
    layout, the symmetric one that carried every p (files saved before), or every state; None
    when none has that many."""
    for lateral, mirror in ((False, True), (False, False), (True, True)):
        kept = carried_states(layout, lateral, mirror)
        if len(kept) == n_columns:
            return kept
    return None


def picked_columns(saved_kept, kept) -> list:
    """The column of every carried state of ``kept`` among a saved layout's ``saved_kept``
    (primal values: the same state's); ValueError if the saved layout lacks one."""
    missing = [i for i in kept if i not in saved_kept]
    if missing:
        raise ValueError(f"the saved states lack states {missing} of this layout")
    return [list(saved_kept).index(i) for i in kept]


def fold_matrix(layout, saved_kept, kept) -> np.ndarray:
    """(len(kept), len(saved_kept)) 0/1: entry (j, s) is 1 when the saved state s is carried
    state j or a mirror duplicate of it (multipliers of its rows and bounds add there; a lateral
    state's are dropped)."""
    sources = state_sources(layout, kept)
    fold = np.zeros((len(kept), len(saved_kept)))
    for s, i in enumerate(saved_kept):
        if sources[i] is not None:
            fold[sources[i], s] = 1.0
    return fold
