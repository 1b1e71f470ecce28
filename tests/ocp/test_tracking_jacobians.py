"""The tracker's fast path on the unsteady lifting line (docs/tracking.md, "Performance"): the step
Jacobians of the CSE'd residual form, cached per aircraft, are the plain AD Jacobians of the
residual; the hold trim from the residual form's Gauss-Newton guess is the trim IPOPT finds; and
the gains from both are the gains of the plain path.  Few strips (6/4/2), GK, h = 10 ms."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics.aircraft import CONTROLS, build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.dynamics.schedule import ControlSchedule
from gkflight.ocp import hold_trim as ht
from gkflight.ocp import tracking as tk
from gkflight.ocp.design_reference import final_trim
from gkflight.ocp.trim import trim

H = 0.01


@pytest.fixture(scope="module")
def pulled():
    """(aircraft, reference): 0.6 s from the 15 m/s trim with the elevator pulled 3 deg after 0.1 s,
    so the flight ends off its trim (the hold's guess has work to do)."""
    config = load_aircraft(DEFAULT_AIRCRAFT).with_strips(6, 4, 2).replace(induced="unsteady-lifting-line")
    aircraft = build_aircraft(config, aero="gk", h=H)
    op = trim(aircraft, 15.0)
    pulled = op.control.copy()
    pulled[CONTROLS.elevator] -= np.radians(3.0)
    schedule = ControlSchedule.from_node_controls([0.0, 0.1, 0.2, 0.6], [op.control, op.control, pulled, pulled],
                                                  "pchip")
    return aircraft, tk.reference_from_schedule(aircraft, op.state, schedule, 0.6)


def _plain_step_jacobians(aircraft) -> ca.Function:
    """The Jacobians of the residual form without merging its subexpressions first."""
    f = aircraft.defect
    args = [ca.SX.sym(f.name_in(i), f.size_in(i)) for i in range(f.n_in())]
    defect = f(*args)
    return ca.Function("plain_defect_jacobians", args, [ca.jacobian(defect, v) for v in args])


def test_the_cached_step_jacobians_are_the_plain_ones(pulled):
    aircraft, reference = pulled
    fast = tk.step_jacobians(aircraft)
    assert tk.step_jacobians(aircraft) is fast                 # built once per aircraft
    plain = _plain_step_jacobians(aircraft)
    for k in (0, reference.steps // 2, reference.steps - 1):
        point = (reference.states[k], reference.states[k + 1], *reference.controls[k:k + 3])
        for name, a, b in zip(("D_x", "D_next", "D_prev", "D_c", "D_cnext"), fast(*point), plain(*point)):
            a, b = np.array(a), np.array(b)
            assert np.abs(b).max() > 0.0, name
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max(), err_msg=f"{name} at step {k}")


def test_the_hold_trim_from_the_residual_form_is_the_ipopt_trim(pulled):
    aircraft, reference = pulled
    guess = ht.hold_guess(aircraft, reference, tk.step_jacobians(aircraft))
    assert guess is not None
    fast = ht.hold_trim(aircraft, reference, tk.step_jacobians(aircraft))
    slow = final_trim(aircraft, reference)                     # IPOPT from trim's default guess
    assert fast.status.startswith("Newton from the given guess") and fast.newton_iterations == 0
    assert "Newton from the given guess" not in slow.status
    assert fast.residual <= 1e-13 and slow.residual <= 1e-11
    np.testing.assert_allclose(fast.state, slow.state, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.control, slow.control, rtol=0, atol=1e-9)


def test_the_gains_are_those_of_the_plain_path(pulled):
    """Gains (and the hold's) from the cached Jacobians and the warm hold trim against those from
    the plain Jacobians about IPOPT's trim, to 1e-9 relative."""
    aircraft, reference = pulled
    fast = tk.tracking_gains(aircraft, reference)
    hold = final_trim(aircraft, reference)
    jacobians = (_plain_step_jacobians(aircraft), tk.chart_jacobians(aircraft))
    A_fast, B_fast = tk.linearise_along(aircraft, reference.states, reference.controls, 1)
    A, B = tk.linearise_along(aircraft, reference.states, reference.controls, 1, jacobians)
    np.testing.assert_allclose(A_fast, A, rtol=0, atol=1e-11 * np.abs(A).max())
    np.testing.assert_allclose(B_fast, B, rtol=0, atol=1e-11 * np.abs(B).max())
    slow = tk.tracking_gains(aircraft, reference, hold=hold)
    for name in ("gains", "hold_gain"):
        a, b = getattr(fast, name), getattr(slow, name)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * np.abs(b).max(), err_msg=name)
    # the hold's DARE cost amplifies the two trims' difference (both at their residual's round-off,
    # about 5e-12 apart in the state) on its least controllable directions: 1.1e-8 of its largest entry
    np.testing.assert_allclose(fast.hold_cost, slow.hold_cost, rtol=0, atol=1e-7 * np.abs(slow.hold_cost).max())
