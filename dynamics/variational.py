"""Quaternion variational integrator (discrete Lagrange-d'Alembert) on R^3 x S^3.

References: Marsden and West, Acta Numerica 10 (2001); Manchester and Peck,
J. Guid. Control Dyn. 39(1) (2016). Equations: docs/integrator.md.

Public API (stable; issue 5 codes against it)
=============================================

Configuration g = (r, q): r (3) position of the body reference point O in the inertial
(NED) frame, q (4) unit attitude quaternion (scalar first, body -> inertial).
Velocities: v (3) inertial velocity of O, omega (3) body-frame angular velocity.
theta (n_theta): time-dependent parameters of the Lagrangian at one time instant,
for the multibody aircraft ``theta = [s (3 n_wings), s_dot (3 n_wings)]``
(joint angles and rates, see ``multibody.Multibody.theta_size``).

State (13 numbers, ``STATE_SIZE``)::

    x_k = [r_k (0:3), q_k (3:7), v_{k-1/2} (7:10), omega_{k-1/2} (10:13)]

slices ``R_SLICE, Q_SLICE, V_SLICE, W_SLICE``. The velocities in x_k are those of the
interval [t_{k-1}, t_k]; g_{k-1} is reconstructed from them:
r_{k-1} = r_k - h v_{k-1/2}, q_{k-1} = q_k (x) f(h omega_{k-1/2}/2)*.

Time parameters of one step: ``thetas = [theta_{k-1}, theta_k, theta_{k+1}]`` (3 n_theta),
the Lagrangian parameters at the three nodes the step touches.

Kinematics of an interval [t_a, t_b], t_b = t_a + h::

    r_b = r_a + h v,   q_b = q_a (x) f(phi),   phi = h omega / 2,
    f(phi) = [sqrt(1 - |phi|^2), phi]

Functions
---------
lagrangian_function(expr, r, q, v, omega, theta) -> casadi.Function
    Wrap an SX expression of L as Function L(r, q, v, omega, theta) -> scalar.

build_discrete_lagrangian(lagrangian, h) -> DiscreteLagrangian
    ``lagrangian``: casadi.Function L(r[3], q[4], v[3], omega[3], theta[n_theta]).
    Trapezoid discrete Lagrangian (symmetric, second order)
        L_d = h/2 [L(r_a, q_a, v, omega, theta_a) + L(r_b, q_b, v, omega, theta_b)].
    Fields (all casadi.Function with inputs (r_a, q_a, v, omega, theta_a, theta_b)):
        .value  -> L_d (scalar)
        .d1     -> D1 L_d (6) = [dL_d/dr_a (inertial), left-trivialised dL_d/deta_a (body)]
        .d2     -> D2 L_d (6) (same at the end point g_b)
    plus .h, .n_theta, .lagrangian. The discrete momentum at node b is
    mu_b = D2 L_d(g_a, g_b) (+ F+ when forced): P = mu[0:3] inertial linear momentum,
    Pi = mu[3:6] body-frame angular momentum.

Interval (frozen dataclass of SX symbols handed to force callbacks)
    r_a, q_a, r_b, q_b, v, omega, theta_a, theta_b, u, z, h, current
    ``current`` is True for the new interval [t_k, t_{k+1}] (v, omega are the
    unknowns v_{k+1/2}, omega_{k+1/2}) and False for the known interval
    [t_{k-1}, t_k] (v, omega from the state). ``u`` is the step input vector
    (controls, extra states such as Goman-Khrabrov p_k, ...; any size n_u),
    ``z`` the extra unknowns of the step (size n_z, may be empty).

ForceCallback: ``force(interval) -> (force_inertial (3), torque_body (3))``
    Mean external force (inertial frame, acting at O) and moment about O (body
    frame) over the interval. The integrator applies F- = F+ = h/2 [force; torque]
    to the two ends of each interval (discrete Lagrange-d'Alembert), evaluated at
    the half-step velocities. Forces not acting at O: add r_arm x F to the torque.
    ``None`` = unforced.

ExtraResidual: ``extra_residual(interval) -> SX (n_z)``, called for the current
    interval only; equations appended to the Newton solve for the extra unknowns z.

build_step_residual(dlag, force=None, n_u=0, n_z=0, extra_residual=None) -> StepResidual
    Fields (casadi.Function):
        .residual(w[6+n_z], x_k[13], thetas[3 n_theta], u[n_u]) -> res[6+n_z]
            w = [v_{k+1/2}, omega_{k+1/2}, z]; res[0:6] is the forced DEL equation
            D2 L_d(g_{k-1}, g_k) + F+_{k-1} + D1 L_d(g_k, g_{k+1}) + F-_k = 0.
        .next_state(w, x_k) -> x_{k+1}[13]  (kinematics of the new interval)
        .constraint(x_k, x_next, thetas, u, z) -> res[6+n_z]
            the DEL residual with w taken from x_next (for transcriptions that
            impose the step as constraints), together with
        .kinematic_defect(x_k, x_next) -> [r_{k+1} - r_k - h v_{k+1/2},
            vec(f(h omega_{k+1/2}/2)* (x) q_k* (x) q_{k+1})] (6)
        .momentum(x_k, theta_{k-1}, theta_k) -> (P[3] inertial, Pi[3] body)
            unforced discrete momentum D2 L_d(g_{k-1}, g_k);
        .angular_momentum_inertial(x_k, theta_{k-1}, theta_k) -> r_k x P + R(q_k) Pi
    plus .n_u, .n_z, .n_theta, .h.

build_step(residual, newton_tol=1e-13, max_iter=30) -> Step
    Fields:
        .function: casadi.Function step(x_k[13], thetas[3 n_theta], u[n_u])
                   -> (x_next[13], z[n_z], health[2])
            ONE differentiable Function (Newton rootfinder, initial guess = the
            state's velocities, Jacobians by the implicit function theorem).
            health = [max |residual| at the returned solution, |phi_{k+1/2}|]; NaN or
            large values mean failure (checked by ``check_health``).
        .residual (the StepResidual), .h

rollout(step, n_steps, compile=False, cache_dir=None) -> casadi.Function
    F(x_0[13], thetas[3 n_theta x N], u[n_u x N]) -> (X[13 x N] = x_1..x_N,
    Z[n_z x N], H[2 x N]) via mapaccum (one call for all steps). With
    compile=True the rollout is C-generated, compiled once and cached under
    ``cache_dir`` (default ~/.cache/gkflight); without a compiler it falls back to
    the uncompiled Function with a warning.

check_health(health, tol=1e-8, first_step=0) -> None
    Raise RuntimeError naming the first step whose Newton solve did not converge
    or whose increment reached |phi| >= 1.

initial_state(dlag, r0, q0, v0, omega0, theta_m1, theta_0) -> x_0 (numpy 13)
    Velocities of the state chosen so that the discrete momentum
    D2 L_d(g_{-1}, g_0) equals the continuous momentum dL/d(v, omega) at t_0
    (this keeps the whole scheme second order).

RigidBody(mass, inertia, gravity=0.0)   convenience (frozen dataclass)
    .simulate(q0, omega0, h, steps, r0=(0,0,0), v0=(0,0,0), force=None,
              torque=None, compile=False) -> Trajectory
    force (inertial, N) and torque (body, N m) constant 3-vectors.

Trajectory (frozen dataclass): t (N+1), r (N+1 x 3), q (N+1 x 4) at the nodes t_k;
    t_half (N), v (N x 3), omega (N x 3) at the half steps t_{k+1/2} (interval
    [t_k, t_{k+1}]); energy etc. are computed by the caller.

How the aircraft (issue 5) plugs in
-----------------------------------
* L from ``multibody.Multibody.lagrangian_function()``; theta = [s, s_dot].
* u = [controls, p_k (Goman-Khrabrov states per strip), ...]. Its ``force`` callback
  computes strip loads from interval.(r_a, q_a, v, omega, theta_a, theta_b, u);
  for interval.current it may compute p_{k+1} explicitly from the half-step
  velocities (exponential update) and use (p_k + p_{k+1})/2; for the previous
  interval it uses p_k. After the step the aircraft computes p_{k+1} from the solved
  x_next (v, omega) with the same expression (pure function), so its own step is
  (x_k, p_k, controls) -> (x_{k+1}, p_{k+1}), composed of this step and that update.
* If it needs implicit extra unknowns, pass n_z and ``extra_residual``; they are
  solved in the same Newton iteration and returned as z.
"""
