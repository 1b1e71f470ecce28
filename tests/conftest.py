"""Session-wide fixtures, and the quick tier.

Fixtures: aircraft of the default case file, each built once per session.

Building an aircraft (symbolic step, Newton rootfinder) takes about a second and many tests
fly the same one, so they share it: ``default_aircraft(aero, h, gravity)`` builds
``build_aircraft(DEFAULT_AIRCRAFT, aero=aero, h=h, gravity=gravity)`` on first use and returns the same object
afterwards; ``level_flight(aero, h)`` adds ``gkflight.ocp.trim.level_flight_start(aircraft, 15 m/s)``.
An ``Aircraft`` is a frozen dataclass of CasADi Functions, so sharing it is safe; a test that
needs a modified case file, other Newton options or a fresh object builds its own.

The quick tier (``python -m pytest -m quick``): every test that is neither ``slow`` nor ``cfd``
nor listed in NOT_QUICK. A quick test compiles no C (not even a load from the kernel cache) and
builds no NLP of a full manoeuvre problem; the guard below fails one that does, so the tier
stays what it says. Membership is measured with ``--durations=0`` from an empty kernel cache
(``GKFLIGHT_CACHE`` pointing at a new folder): a test over about a second goes into NOT_QUICK.
"""
import casadi as ca
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.dynamics import compiled
from gkflight.ocp.trim import level_flight_start

LEVEL_FLIGHT_SPEED = 15.0


@pytest.fixture(scope="session")
def default_aircraft():
    """Factory (aero="gk", h=1e-3, gravity=None) -> the default aircraft, built once per arguments."""
    built = {}

    def get(aero="gk", h=1e-3, gravity=None):
        key = (aero, float(h), None if gravity is None else float(gravity))
        if key not in built:
            built[key] = build_aircraft(DEFAULT_AIRCRAFT, aero=aero, h=h, gravity=gravity)
        return built[key]

    return get


@pytest.fixture(scope="session")
def level_flight(default_aircraft):
    """Factory (aero, h) -> (aircraft, x0, trim control) of steady level flight at 15 m/s."""
    solved = {}

    def get(aero="gk", h=1e-3):
        key = (aero, float(h))
        if key not in solved:
            aircraft = default_aircraft(aero, h)
            solved[key] = (aircraft, *level_flight_start(aircraft, LEVEL_FLIGHT_SPEED))
        return solved[key]

    return get


COMPILES = "compiles C (or loads a compiled kernel)"
COMPILES_IN_A_CHILD = "compiles C in child processes (the guard sees only this process)"
SOLVES_OCP = "solves a full manoeuvre OCP"
SECONDS = "takes seconds on one core (builds, flies or fits more than a quick check needs)"
CLUSTER = "starts a Dask cluster"
BROWSER = "starts a headless browser"

#: Tests outside the quick tier: "test_file.py" (the whole module) or "test_file.py::test_name"
#: (every parametrisation) -> why. File names, not paths: a module may move between folders.
NOT_QUICK = {
    "test_design_tracking.py::test_tracking_the_design_keeps_the_finer_flight_nearer_the_design": SECONDS,
    "test_design_tracking.py::test_resampled_design_interpolates_the_staggered_states_between_midpoints": SECONDS,
    "test_design_tracking.py::test_reference_kind_is_checked": SECONDS,
    "test_induced_flow.py::test_trim_and_linearisation_work_with_the_lifting_line": SECONDS,
    "test_unsteady_lifting_line.py": SECONDS,
    "test_induced_flow.py::test_symmetric_flight_gives_exactly_symmetric_lift_and_no_rolling_moment": SECONDS,
    "test_induced_flow.py::test_step_derivatives_with_the_lifting_line_and_added_mass_match_finite_differences": SECONDS,
    "test_induced_flow.py::test_options_off_leave_the_step_unchanged": SECONDS,
    "test_aircraft.py::test_defect_vanishes_on_the_step_and_its_jacobian_gives_the_step_jacobian": SECONDS,
    "test_aircraft.py::test_gk_and_quasistatic_coincide_slow_differ_fast": SECONDS,
    "test_actuator_energy.py::test_joint_work_is_the_change_of_mechanical_energy_in_vacuum_to_second_order": SECONDS,
    "test_actuator_energy.py::test_joint_work_closes_the_energy_balance_with_aerodynamics": SECONDS,
    "test_actuator_energy.py::test_symmetric_motion_loads_both_wings_alike_and_reports_per_joint": SECONDS,
    "test_actuator_energy.py::test_node_function_is_the_discrete_torque_and_the_reports_numbers": SECONDS,
    "test_aircraft.py::test_glide_energy_balance_is_second_order": SECONDS,
    "test_aircraft.py::test_mirror_symmetry_no_lateral_motion": SECONDS,
    "test_aircraft.py::test_step_jacobians_match_finite_differences_post_stall": SECONDS,
    "test_aircraft.py::test_unpowered_glide_energy_balance": SECONDS,
    "test_campaign.py::test_a_worker_killed_mid_campaign_still_completes_every_case_once": CLUSTER,
    "test_campaign.py::test_interrupted_campaign_rerun_computes_only_the_missing_cases": SECONDS,
    "test_campaign.py::test_serial_and_two_worker_cluster_give_bitwise_identical_cases": CLUSTER,
    "test_campaign.py::test_stability_sweep_and_map_on_the_engine_match_the_in_process_pass": CLUSTER,
    "test_added_mass.py::test_added_mass_reduces_the_k140_lift_error": SECONDS,
    "test_added_mass.py::test_delays_refitted_with_added_mass_improve_the_fitted_and_the_unseen_loops": SECONDS,
    "test_added_mass.py::test_added_mass_meets_the_loop_target": SECONDS,
    "test_added_mass.py::test_taylor_drive_with_added_mass_meets_the_loop_target": SECONDS,
    "test_added_mass.py::test_lag_drive_with_added_mass_meets_the_loop_target": SECONDS,
    "test_added_mass.py::test_the_lagged_drives_meet_the_k140_bound": SECONDS,
    "test_added_mass.py::test_identification_scores_the_unseen_loop_periodic": SECONDS,
    "test_taylor_drive_unchanged.py": SECONDS,
    "test_angle_lag_aircraft.py": SECONDS,
    "test_gk_drive_cli.py::test_loops_cli_gk_drive_flag": SECONDS,
    "test_gk_drive_cli.py::test_identify_transient_cli_recovers_the_delays_of_a_lagged_drive": SECONDS,
    "test_identification_added_mass.py": SECONDS,
    "test_loops_added_mass.py::test_loops_cli_added_mass_flag": SECONDS,
    "test_cli_arguments.py::test_failed_trim_is_an_error_unless_untrimmed": SECONDS,
    "test_cli_bom.py::test_aircraft_and_schedule_files_with_a_bom": SECONDS,
    "test_cli_faults.py::test_a_compile_cache_path_that_is_a_file_says_it_is_the_compile_cache": COMPILES,
    "test_cli_paper.py": SOLVES_OCP,
    "test_closed_loop.py": COMPILES,
    "test_tracker_rates.py": COMPILES,
    "test_tracking_unsteady.py": SECONDS,
    "test_tracking_jacobians.py": SECONDS,
    "test_closed_loop_campaign.py": COMPILES,
    "test_cobra.py": SOLVES_OCP,
    "test_design.py::test_cobra_spec_gives_the_cobra_nlp_and_its_solution": SOLVES_OCP,
    "test_design.py::test_cobra_spec_with_the_trimmed_finish_gives_that_nlp": SECONDS,
    "test_design.py::test_asymmetric_spec_carries_every_state_and_its_rudder": SECONDS,
    "test_design.py::test_specs_the_designer_cannot_build_are_refused_by_key": SECONDS,
    "test_quasistatic_design_on_gk.py": SECONDS,
    "test_design.py::test_load_factor_and_hinge_forces_at_a_trim": SECONDS,
    "test_design.py::test_gk_spec_carries_the_separation_and_the_delay_scale": SECONDS,
    "test_design_reversal.py::test_reversal_nlp_frees_the_rudder_and_each_wing": SECONDS,
    "test_design_reversal.py::test_plain_rollout_is_symmetric_and_the_biased_one_turns": SECONDS,
    "test_shipped_designs.py::test_shipped_design_replays_meets_its_path_and_flies_its_events_at_1_ms": SOLVES_OCP,
    "test_design_cli.py": SOLVES_OCP,
    "test_joint_limits.py": SOLVES_OCP,
    "test_evaluation_angles.py::test_trimmed_finish_heading_south_is_level_and_the_same_fixed_point": SECONDS,
    "test_control_rates.py::test_reduced_cobra_meets_a_tight_elevator_rate_limit_on_every_interval": SOLVES_OCP,
    "test_trimmed_finish.py::test_trimmed_finish_ends_at_the_steps_fixed_point": SOLVES_OCP,
    "test_trimmed_finish.py::test_trimmed_finish_rows_are_independent_along_the_dynamics": SECONDS,
    "test_trimmed_finish.py::test_multipliers_of_rows_a_problem_leaves_out_are_dropped_by_name": SECONDS,
    "test_state_reduction.py::test_the_mirror_reduction_of_the_circulations_is_exact": SECONDS,
    "test_cobra_gk.py::test_delay_scale_is_the_aircraft_with_scaled_delays": SECONDS,
    "test_cobra_gk.py::test_multipliers_of_a_design_of_other_strips_carry_over_unscaled": SECONDS,
    "test_cobra_gk.py::test_split_kernels_compile_into_one_library": COMPILES,
    "test_cobra_gk.py::test_split_kernels_give_the_same_derivatives_and_iterations": SOLVES_OCP,
    "test_compile_cache.py": COMPILES_IN_A_CHILD,
    "test_fast_rollout.py": COMPILES,
    "test_gk_step.py": SECONDS,
    "test_identification_cli.py::test_identify_cli_half_polar_records_its_range": SECONDS,
    "test_identification_cli.py::test_identify_transient_cli": SECONDS,
    "test_identification_cli.py::test_large_polar_fit_shows_progress_even_with_quiet": SECONDS,
    "test_identification_profile_drag.py::test_regeneration_reproduces_the_profile_drag_files": SECONDS,
    "test_identification_quasistatic.py::test_drag_constraint_keeps_drag_nonnegative_for_every_p": SECONDS,
    "test_identification_quasistatic.py::test_half_polar_is_fitted_on_its_range_only": SECONDS,
    "test_identification_transient.py::test_glasgow_deep_stall_gk_beats_quasistatic": SECONDS,
    "test_identification_transient.py::test_recovery_of_delays_from_start_30_percent_off": SECONDS,
    "test_identification_wing.py::test_regeneration_reproduces_the_shipped_files": SECONDS,
    "test_multistart.py": SOLVES_OCP,
    "test_kernel_speed.py::test_cached_kernels_equal_fresh_ones_and_serve_every_horizon": COMPILES,
    "test_kernel_speed.py::test_new_kernels_reach_the_old_solution_on_a_reduced_cobra": SOLVES_OCP,
    "test_kernel_speed.py::test_default_strategy_from_the_rollout_is_two_phase_and_at_least_as_good": SOLVES_OCP,
    "test_montecarlo.py::test_all_zero_dispersions_fly_the_nominal_trajectory": SECONDS,
    "test_montecarlo.py::test_montecarlo_study_resumes_and_extends": SECONDS,
    "test_montecarlo_sections.py::test_shape_covariance_predicts_the_scatter_of_refits": SECONDS,
    "test_openfoam_shipped.py::test_aircraft_section_file_holds_the_wing_shape_and_the_delays_fitted_with_it":
        SECONDS,
    "test_openfoam_shipped.py::test_identify_transient_reproduces_the_shipped_delays_from_the_shipped_files":
        SECONDS,
    "test_packaging.py": SECONDS,
    "test_parametric.py::test_changing_a_parameter_value_does_not_recompile": COMPILES,
    "test_parametric.py::test_parametric_step_with_dispersed_values_equals_the_baked_dispersed_aircraft": SECONDS,
    "test_parametric.py::test_parametric_step_with_nominal_values_reproduces_the_baked_step": SECONDS,
    "test_simulate_interrupt.py": SECONDS,
    "test_stability.py::test_linear_system_matches_nonlinear_elevator_doublet": SECONDS,
    "test_stability.py::test_phugoid_fitted_and_spiral_rate_from_the_nonlinear_response": SECONDS,
    "test_stability.py::test_phugoid_is_070_of_lanchester_because_alpha_drops_with_speed": SECONDS,
    "test_stability.py::test_pitch_damping_sets_the_phugoid_alpha_swing": SECONDS,
    "test_stability.py::test_roots_agree_between_1_ms_and_10_ms": SECONDS,
    "test_stability.py::test_short_period_fitted_to_the_nonlinear_response": SECONDS,
    "test_stability_cli.py::test_boundary_is_refined_not_read_off_the_grid": SECONDS,
    "test_stability_cli.py::test_study_with_a_dihedral_sweep_finds_and_confirms_the_spiral_boundary": SECONDS,
    "test_stability_cli.py::test_two_sweeps_make_a_map_with_boundaries_along_the_second": SECONDS,
    "test_study_folders.py::test_identify_from_python_writes_an_atomic_folder_with_a_manifest": SECONDS,
    "test_stability_no_trim.py::test_map_cells_without_a_trim_are_rows_and_counted_even_when_quiet": SECONDS,
    "test_stability_no_trim.py::test_speed_sweep_records_each_point_without_a_trim_and_its_reason": SECONDS,
    "test_step_in_nlp.py::test_ipopt_converges_and_meets_the_pitch_target": SOLVES_OCP,
    "test_step_in_nlp.py::test_resimulated_trajectory_agrees_step_for_step": SOLVES_OCP,
    "test_structure.py::test_reversed_strip_set_order_gives_the_same_flight": SECONDS,
    "test_tracking.py::test_gains_from_exact_jacobians_equal_finite_difference_ones": SECONDS,
    "test_tracking.py::test_gk_design_on_its_own_aircraft_at_a_finer_step": SECONDS,
    "test_transcription.py::test_compiled_kernels_solve_the_same_problem": COMPILES,
    "test_trim.py::test_infeasible_trims_name_the_cause_and_solver_status": SECONDS,
    "test_variational.py::test_free_asymmetric_body_long_run": COMPILES,
    "test_variational.py::test_moving_wings_conserve_momentum_and_reorient_body": SECONDS,
    "test_variational.py::test_moving_wings_conserve_nonzero_momentum": SECONDS,
    "test_view.py::test_a_monte_carlo_run_becomes_a_fan_replay": SECONDS,
    "test_view.py::test_index_of_a_real_study_run_links_its_figures_and_replay": SECONDS,
    "test_view_browser.py": BROWSER,
    "test_wind.py::test_galilean_defect_of_the_discrete_lagrangian_is_second_order": SECONDS,
    "test_wind.py::test_uniform_wind_is_galilean_to_rounding": SECONDS,
}

#: An NLP with more decision variables than this is a full manoeuvre problem (the reduced cobra
#: has thousands); the transcription's own checks (double integrator, pendulum) stay below it.
QUICK_MAX_NLP_VARIABLES = 1000


def not_quick_reason(item):
    """Why ``item`` is outside the quick tier, or None."""
    if item.get_closest_marker("slow") or item.get_closest_marker("cfd"):
        return "slow or cfd"
    module = item.path.name
    return NOT_QUICK.get(module) or NOT_QUICK.get(f"{module}::{getattr(item, 'originalname', item.name)}")


def pytest_collection_modifyitems(config, items):
    for item in items:
        if not_quick_reason(item) is None:
            item.add_marker(pytest.mark.quick)


def guard_quick_test(monkeypatch, where):
    """Make ``where`` (a quick test) fail at its first C compile or cache load (every one goes
    through ``compiled.find_compiler``) and at building an NLP over QUICK_MAX_NLP_VARIABLES."""
    def no_compiler():
        pytest.fail(f"{where} is in the quick tier but compiles C: add it to NOT_QUICK in tests/conftest.py")

    real_nlpsol = ca.nlpsol

    def small_nlpsol(name, plugin, problem, *args, **kwargs):
        x = problem.get("x") if isinstance(problem, dict) else None
        if x is not None and x.numel() > QUICK_MAX_NLP_VARIABLES:
            pytest.fail(f"{where} is in the quick tier but builds an NLP of {x.numel()} variables (a full OCP): "
                        "add it to NOT_QUICK in tests/conftest.py")
        return real_nlpsol(name, plugin, problem, *args, **kwargs)

    monkeypatch.setattr(compiled, "find_compiler", no_compiler)
    monkeypatch.setattr(ca, "nlpsol", small_nlpsol)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """Every quick test runs under guard_quick_test, from the set-up of its fixtures to their
    teardown: a module fixture that compiles or solves a full OCP is caught too (an autouse
    fixture would only guard the test's own body and function-scoped fixtures)."""
    if item.get_closest_marker("quick") is None:
        yield
        return
    patch = pytest.MonkeyPatch()
    guard_quick_test(patch, f"{item.path.name}::{getattr(item, 'originalname', item.name)}")
    try:
        yield
    finally:
        patch.undo()
