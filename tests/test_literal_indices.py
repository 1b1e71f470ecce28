"""The literal-index rule over the packages: every index into a state, control or step input
(``x[3:7]``, ``controls[:, 3]``, ``states[..., 13:]``, ``step(...)[0]``) goes through the named
layouts (StateLayout, ControlLayout/CONTROLS, StepInputLayout), the quaternion and NED
component names (``quat.Q_VECTOR``, ``quat.DOWN``) or a Function output by name.  Anything else a
literal indexes is listed per module and subscripted name with what it is; a listing that no
longer matches fails too, so the list only shrinks."""
import pytest

from tests.helpers.source_rules import (LITERAL_SUBSCRIPT, PACKAGES, assert_listed, code_lines, relative,
                                        scanned_files, subscripted_name)


# Literal indices anywhere in the packages -----------------------------------------------------


#: Subscripted names that are never a state or control vector, anywhere -> reason.
NOT_STATE_OR_CONTROL = {
    "shape": "array dimensions",
    "argv": "command-line arguments",
    "axes": "a grid of plot axes",
    "get_ylim()": "matplotlib's (bottom, top)",
    "get_legend_handles_labels()": "matplotlib's (handles, labels)",
    "lstsq()": "numpy's (solution, residuals, rank, singular values)",
    "nnls()": "scipy's (solution, residual norm)",
    "hessian()": "casadi's (Hessian, gradient)",
    "flatnonzero()": "numpy's indices of the true entries (the first one, for a message)",
    "atleast_1d()": "the first of the plot axes",
    "unpack()": "struct's tuple of decoded values",
    "split()": "pieces of a string",
    "splitlines()": "lines of a string",
    "rsplit()": "pieces of a string",
    "lstrip()": "characters of a string",
    "tokens": "words of a parsed text line",
    "fields": "numbers of a parsed text line",
    "time": "time samples (first, last, spacing)",
    "time_s": "time samples (first, last, spacing)",
    "t": "time samples (first, last, spacing)",
    "amplitude": "a spectrum's amplitudes (the mean first)",
    "k_conservative": "a spectrum's reduced frequencies (the mean first)",
    "k_optimistic": "a spectrum's reduced frequencies (the mean first)",
    "bad": "indices of the rows that failed a check, for the message",
    "hinge_point_m": "a point in body axes (x, y, z)",
    "position_m": "a point in body axes (x, y, z)",
    "root_quarter_chord_m": "a point in body axes (x, y, z)",
}

#: Reasons shared by several entries below.
TIME_ROWS = "time rows of a trajectory (first node, or the node shift c_prev/c/c_next), never a component"
FIRST_ITEM = "the first of a list of runs/cases/results (the nominal one), not a vector component"
LOW_HIGH = "a (low, high) pair"

#: "path: subscripted name" -> reason it is no index into a state, control or step input
LITERAL_INDICES = {
    "cases/campaigns/dispersions.py: DISPERSIONS[]": "a dispersion's (size, unit, text) entry: its size",
    "cases/campaigns/dispersions.py: found": "the one value found for a size-1 dispersion",
    "cases/campaigns/dispersions.py: get()": "the drawn (t1, t2) wing delays",
    "cases/campaigns/dispersions.py: sorted()": "the first unknown name, for the message",
    "cases/campaigns/dispersions.py: values": "the one value of a size-1 dispersion",
    "cases/campaigns/engine.py: missing[]": "a (key, case) pair of the missing results: its key",
    "cases/campaigns/flight.py: _pitch_deg()": "the one pitch of a one-row array of quaternions",
    "cases/campaigns/flight.py: altitude": TIME_ROWS,
    "cases/campaigns/flight.py: ravel()": "the scalar of a one-element Euler angle",
    "cases/campaigns/flight.py: sample()": "the one row (t = 0) of a sampled schedule",
    "cases/studies/acmi.py: a": "columns of a parsed ACMI object table (time, position, Euler angles)",
    "cases/studies/acmi.py: line": "a text line of an ACMI file (a marker character first)",
    "cases/studies/acmi.py: lines": "the lines of an ACMI file (after its two header lines)",
    "cases/studies/acmi.py: reference": "the (longitude, latitude) of the reference point",
    "cases/studies/browser.py: size": "the browser window's (width, height)",
    "cases/studies/cfd_pitching.py: block_mesh_dict()": "the (text, mesh info) pair of the mesh writer",
    "cases/studies/cfd_pitching.py: cycles_per_k": "the one cycle count shared by every reduced frequency",
    "cases/studies/cfd_pitching.py: steady_alpha_deg": "the first and last angle of the steady sweep",
    "cases/studies/cfd_pitching.py: steady_runs": FIRST_ITEM,
    "cases/studies/closed_loop_campaign.py: closed_results": FIRST_ITEM,
    "cases/studies/closed_loop_campaign.py: open_cases": FIRST_ITEM,
    "cases/studies/closed_loop_campaign.py: open_results": FIRST_ITEM,
    "cases/studies/closed_loop_campaign.py: pitch_deg()": "the one pitch of one quaternion",
    "cases/studies/closed_loop_campaign.py: r[]": TIME_ROWS,
    "cases/studies/closed_loop_campaign.py: reference_controls": TIME_ROWS,
    "cases/studies/closed_loop_campaign.py: reference_states": TIME_ROWS,
    "cases/studies/closed_loop_campaign.py: results": FIRST_ITEM,
    "cases/studies/cobra.py: comparison": "the (flights, schedule, flown, tip) of the comparison: its flights",
    "cases/studies/cobra_plots.py: FLIGHT_STYLES[]": "a flight's (style, title) pair",
    "cases/studies/cobra_plots.py: key": "a (flight, model) key pair",
    "cases/studies/cobra_plots.py: p": TIME_ROWS,
    "cases/studies/flight_frames.py: rotate_inverse()": "the specific force in body axes (x, y, z): its z",
    "cases/studies/flight_frames.py: v_body": "velocities in body axes (x, y, z)",
    "cases/studies/flight_plots.py: group": "the first of a group of strips",
    "cases/studies/identify.py: polar_files": "the first of the polar files",
    "cases/studies/identify.py: polars": "the one polar read",
    "cases/studies/loops.py: motions": "the first motion of a result",
    "cases/studies/loops.py: quasistatic_coefficients()": "the (c_l, c_d, c_m) of the quasistatic model: c_l",
    "cases/studies/montecarlo.py: nominal[]": TIME_ROWS,
    "cases/studies/montecarlo.py: r[]": TIME_ROWS,
    "cases/studies/montecarlo.py: results": FIRST_ITEM,
    "cases/studies/replay.py: euler_deg": "(yaw, pitch, roll) columns of the display frames",
    "cases/studies/simulate.py: pitch_deg": TIME_ROWS,
    "cases/studies/simulate.py: reference_states": TIME_ROWS,
    "cases/studies/simulate.py: sample()": "the one row (t = 0) of a sampled schedule",
    "cases/studies/stability.py: _last": "the progress reporter's (count, time) of its last report",
    "cases/studies/stability.py: bounds": LOW_HIGH,
    "cases/studies/stability.py: doublet": "a doublet on the control nodes: the rows of c_next",
    "cases/studies/stability.py: names": "the one name of a sweep",
    "cases/studies/stability.py: parts": "the (start, stop, count) fields of a sweep option",
    "cases/studies/stability.py: sweeps": "the first (name, start, stop, count) sweep",
    "cases/studies/stability.py: values": "the first and last value of a sweep",
    "cases/studies/tracking_plots.py: controls": TIME_ROWS,
    "cases/studies/tracking_plots.py: pitch_deg()": "the one pitch of one quaternion",
    "cases/studies/tracking_plots.py: r[]": TIME_ROWS,
    "cases/studies/view.py: files_in": "the first of the input files",
    "cases/studies/view.py: trajectories": "the first of the flights read",
    "dynamics/aerofoil.py: valid": "the (low, high) valid angle range",
    "dynamics/aircraft.py: bounds": "(low, high) columns of the strips' valid angle ranges",
    "dynamics/aircraft_functions.py: args": "the step's input symbols: x first, x_next inserted after it",
    "dynamics/aircraft_functions.py: names": "the step's input names: x first, x_next inserted after it",
    "dynamics/airframe.py: values": "a (low, high) pair of a case-file range",
    "dynamics/batch.py: aircraft_args": "the (args, kwargs) of build_aircraft",
    "dynamics/batch.py: bounds": "chunk edges over the cases",
    "dynamics/batch.py: controls": TIME_ROWS,
    "dynamics/batch.py: input_names": "the kernel's inputs after its first (the start states)",
    "dynamics/batch.py: p": "a chunk's (outputs, flown inputs) pair",
    "dynamics/batch.py: parts": "the outputs of the first chunk",
    "dynamics/batch.py: per_case": "the step inputs of the first case (for their names)",
    "dynamics/batch.py: w": TIME_ROWS,
    "dynamics/cache.py: current": "a (weak reference to the aircraft, value) cache entry",
    "dynamics/cache.py: entry": "a (weak reference to the aircraft, value) cache entry",
    "dynamics/compiled.py: job": "a compile job's tuple: its subprocess",
    "dynamics/compiled.py: used": "the one compiler used",
    "dynamics/controller.py: noise": "the noise of the first case (None when there is none)",
    "dynamics/controller.py: window": "rows (nodes) of the controller's control window after the two held ones",
    "dynamics/fast_rollout.py: ()": "the (symbol, path) pair: the library path",
    "dynamics/fast_rollout.py: input_names": "the kernel's inputs after its first (the start states)",
    "dynamics/fast_rollout.py: input_sizes": "the kernel's input sizes: the start states first",
    "dynamics/fast_rollout.py: parts": "a vertsplit of the lifted kernel: residual first, then outputs",
    "dynamics/induced.py: chord_axis": "the one strip row of the carry-through strip set",
    "dynamics/induced.py: chord_m": "the one strip row of the carry-through strip set",
    "dynamics/induced.py: hinge": "the hinge point in body axes (x, y, z)",
    "dynamics/induced.py: normal_axis": "the one strip row of the carry-through strip set",
    "dynamics/induced.py: pitch_rates": "the section pitch rate at the (previous, current) node",
    "dynamics/induced.py: quarter_chord_m": "the one strip row of the carry-through strip set",
    "dynamics/induced.py: section_coefficients()": "the (c_l, c_d, c_m) of a section: c_l",
    "dynamics/induced.py: width_m": "the one strip row of the carry-through strip set",
    "dynamics/multibody.py: masses": "(mass, com, inertia) per body: the fuselage first, then the wings",
    "dynamics/multibody.py: rz": "a column (body axis) of a joint rotation matrix",
    "dynamics/multibody.py: rzx": "a column (body axis) of a joint rotation matrix",
    "dynamics/parameters.py: bound": "a parameter's (lower bound, exclusive) pair",
    "dynamics/pitching.py: alpha": "time samples of a pitching motion (periodic closure)",
    "dynamics/pitching.py: alpha_mid": "time samples of a pitching motion (the first)",
    "dynamics/pitching.py: alpha_rate_mid": "time samples of a pitching motion (the first)",
    "dynamics/pitching.py: fine": "time samples (midpoints)",
    "dynamics/pitching.py: step": "the one step size (an array of one)",
    "dynamics/pitching.py: time[]": "time samples of the last cycle (first)",
    "dynamics/schedule.py: angles": "the one row of the joint-angle table of a one-row schedule",
    "dynamics/schedule.py: later": "indices of the later bad rows (the first one, for a message)",
    "dynamics/schedule.py: moving": "indices of the moving rows (the first one)",
    "dynamics/schedule.py: present": "the one column name present",
    "dynamics/schedule.py: row": "a parsed text row: its first cell",
    "dynamics/schedule.py: rows": "(line, cells) rows of a parsed file: the header first",
    "dynamics/simulate.py: controls": TIME_ROWS,
    "dynamics/simulate.py: entries": "indices of the excursions (the first one)",
    "dynamics/simulate.py: omega_state": TIME_ROWS,
    "dynamics/simulate.py: out": "the one case of a one-case rollout output",
    "dynamics/simulate.py: outputs": "the outputs of the first chunk (for their names)",
    "dynamics/simulate.py: states": TIME_ROWS,
    "dynamics/simulate.py: v_state": TIME_ROWS,
    "dynamics/simulate.py: winds": TIME_ROWS,
    "dynamics/strip.py: edges": "spanwise strip edges (midpoints)",
    "dynamics/validity.py: k": "a spectrum's reduced frequencies (the mean first)",
    "dynamics/variational.py: out": "a force callback's (force_inertial, torque_body) pair",
    "identification/histories.py: needed": "the needed columns after the time column",
    "identification/openfoam/case.py: REYNOLDS_RANGE": LOW_HIGH,
    "identification/openfoam/mesh.py: linspace()": "interior points of a grid",
    "identification/openfoam/mesh.py: lower_split": "an (x, y) point of the section",
    "identification/openfoam/mesh.py: surface()": "the one (x, y) surface point",
    "identification/openfoam/mesh.py: upper_split": "an (x, y) point of the section",
    "identification/openfoam/results.py: abs()": "a spectrum without its mean",
    "identification/openfoam/results.py: alpha": "time samples of a CFD history (the first)",
    "identification/openfoam/results.py: chosen": "columns of a parsed OpenFOAM force table (time, c_d, ...)",
    "identification/openfoam/results.py: grid": "time samples (the spacing)",
    "identification/openfoam/results.py: means": "window means of (c_l, c_d, c_m): c_l",
    "identification/openfoam/results.py: r": "columns of a parsed OpenFOAM force table row",
    "identification/openfoam/results.py: rfftfreq()": "spectrum frequencies without the mean",
    "identification/openfoam/results.py: rows": "columns of a parsed OpenFOAM force table (time first)",
    "identification/openfoam/results.py: segment": "rows of a parsed OpenFOAM force table (the first time)",
    "identification/openfoam/results.py: t[]": "time samples of the chosen window (first, last)",
    "identification/polars.py: rows": "rows of a parsed polar table (the first line number)",
    "identification/quasistatic.py: WIDTH_BOUNDS": LOW_HIGH,
    "identification/quasistatic.py: alpha_deg": "the first and last angle of a polar",
    "identification/quasistatic.py: best": "the best (sse, ...) fit so far",
    "identification/quasistatic.py: s": "singular values (the largest first)",
    "identification/quasistatic.py: sinusoid_candidates()": "the best (sse, A, B, C, D) candidate",
    "identification/quasistatic.py: slope_floor": "a (slope, floor) fit",
    "identification/quasistatic.py: theta": "packed coefficient shapes, 8 numbers each",
    "identification/record_checks.py: IMPLIED_K_RANGE": LOW_HIGH,
    "identification/record_checks.py: _linear_fit()": "a (intercept, slope) fit",
    "identification/record_checks.py: spectrum": "Fourier coefficients (the mean first)",
    "identification/record_checks.py: uniform": "time samples (first, last)",
    "identification/section_geometry.py: chord": "an (x, y) chord vector of a section",
    "identification/section_geometry.py: data": "(line, numbers) rows of a coordinate file: the count line first",
    "identification/section_geometry.py: lower": "(x, y) points of a section's lower surface",
    "identification/section_geometry.py: normalised": "(x, y) points of a section (first and last)",
    "identification/section_geometry.py: p": "(x, y) points of a section",
    "identification/section_geometry.py: points": "(x, y) points of a section",
    "identification/section_geometry.py: polyline": "(x, y) points of a section",
    "identification/section_geometry.py: q": "(x, y) points of a section",
    "identification/section_geometry.py: r": "(x, y) points of a section",
    "identification/section_geometry.py: rows": "(line, text) rows of a coordinate file: the title first",
    "identification/section_geometry.py: spline()": "(x, y) points of a section spline: x",
    "identification/section_geometry.py: u": "curve parameter samples",
    "identification/section_geometry.py: upper": "(x, y) points of a section's upper surface",
    "identification/section_geometry.py: x": "chordwise samples",
    "identification/tables.py: phase": "phase samples (first, last)",
    "identification/tables.py: records": "(line, cells) rows of a table: the header first",
    "identification/tables.py: row": "a parsed table row: its first cell",
    "identification/transient.py: alpha": "time samples of a record",
    "identification/transient.py: b": LOW_HIGH,
    "identification/transient.py: rate": "time samples of a record",
    "ocp/cobra.py: scales": "a homotopy's delay scales (first, next)",
    "ocp/cobra.py: step_of()": "x_next, the first output of the baked or parametric (closure) step",
    "ocp/cobra.py: targets": "the first control a channel drives (a CONTROLS index)",
    "ocp/warm_start.py: C": TIME_ROWS,
    "ocp/warm_start.py: X": TIME_ROWS,
    "ocp/warm_start.py: src_parts": "multipliers per constraint group: the dynamics group first",
    "ocp/controls.py: her_r": "an entry of the Hermite parametrisation matrix (interval, coefficient)",
    "ocp/controls.py: matrix": "an entry of the Hermite parametrisation matrix (interval, coefficient)",
    "ocp/controls.py: r": "a bound row (name, coefficients, lower, upper, nominal)",
    "ocp/controls.py: rate_targets": "the first control a channel drives (a CONTROLS index)",
    "ocp/controls.py: targets": "the first control a channel drives (a CONTROLS index)",
    "dynamics/actuator_energy.py: controls": TIME_ROWS,
    "dynamics/actuator_energy.py: states": TIME_ROWS,
    "ocp/evaluation.py: C": TIME_ROWS,
    "ocp/evaluation.py: alpha": TIME_ROWS,
    "ocp/evaluation.py: p": TIME_ROWS,
    "ocp/evaluation.py: pitch": TIME_ROWS,
    "ocp/evaluation.py: r_down": TIME_ROWS,
    "ocp/evaluation.py: speed": TIME_ROWS,
    "ocp/kernels.py: block_function()": "a (Function, rows, columns) block: the Function",
    "ocp/kernels.py: edges": "block edges over the unknowns",
    "ocp/kernels.py: kernels": "the (residual, Jacobian, Hessian) kernels",
    "ocp/design_checks.py: C": TIME_ROWS,
    "ocp/design_checks.py: X": TIME_ROWS,
    "ocp/design_checks.py: ravel()": TIME_ROWS,
    "ocp/manoeuvre.py: ()": "the first event, or None",
    "ocp/manoeuvre.py: band": LOW_HIGH,
    "ocp/manoeuvre.py: scales": "a homotopy's delay scales (first, next)",
    "ocp/manoeuvre_parts.py: band": LOW_HIGH,
    "ocp/manoeuvre_parts.py: ends": "the first end condition, for the message",
    "ocp/manoeuvre_parts.py: fields()": "a dataclass's fields after the kind",
    "ocp/manoeuvre_parts.py: n": "the first letter of a state name (its group)",
    "ocp/manoeuvre_parts.py: quantity": "the first letter of a state name (its group)",
    "ocp/manoeuvre_parts.py: speed_m_s": LOW_HIGH,
    "ocp/modal_fit.py: V": "rows of a Hankel matrix of the signal",
    "ocp/modal_fit.py: exponents": "fitted (real, imaginary) exponent pairs",
    "ocp/nlp.py: array": "the one value of a scalar option",
    "ocp/problem.py: step()": "x_next, the first output of the caller's step Function (any number of outputs)",
    "ocp/spec_file.py: numbers": LOW_HIGH,
    "ocp/spec_file.py: unknown": "the first unknown key, for the message",
    "ocp/spec_file.py: v": "the first item of a list (a table of dicts)",
    "ocp/stability.py: com": "the centre of mass in body axes (x, y, z)",
    "ocp/stability.py: d": "the perturbation (d_alpha, d_q, d_V) of the derivatives",
    "ocp/stability.py: force": "a force in body axes (x, y, z)",
    "ocp/stability.py: found": "the first mode of that name",
    "ocp/stability.py: torque": "a torque in body axes (x, y, z)",
    "ocp/stability.py: vb": "a velocity rotated into body axes (x, y, z)",
    "ocp/stability.py: wind": "the wind angles (speed, alpha, beta)",
    "ocp/stability_sweep.py: ()": "the first boundary of a mode, or None",
    "ocp/stability_sweep.py: runs[]": "a run's [start, end, open] record",
    "ocp/stability_sweep.py: trimmed": "consecutive trimmed sweep points",
    "ocp/stability_sweep.py: values": "the two parameters' sweep values",
    "ocp/strategy.py: strips": "the (wing, tail, fin) strip counts of the continuation",
    "ocp/strategy.py: targets": "the next delay scale of the homotopy",
    "ocp/tracking.py: C": TIME_ROWS,
    "ocp/tracking.py: A": "the one period's matrix of a time-invariant linearisation",
    "ocp/tracking.py: B": "the one period's matrix of a time-invariant linearisation",
    "ocp/design_reference.py: C": TIME_ROWS,
    "ocp/design_reference.py: controls": TIME_ROWS,
    "ocp/design_reference.py: full": TIME_ROWS,
    "ocp/design_reference.py: states": TIME_ROWS,
    "ocp/design_reference.py: out": TIME_ROWS,
    "ocp/design_tracking.py: states": TIME_ROWS,
    "ocp/tracking.py: out_of": "rows of a selection matrix after the first",
    "ocp/tracking.py: rates": "stencil weight rows (nodes), not controls",
    "ocp/tracking.py: value_w": "stencil weights (du_{j+1}, du_j, du_{j-1}) of a node",
    "ocp/tracking.py: values": "stencil weight rows (nodes), not controls",
    "ocp/tracking.py: w": "the first period's weight matrix",
    "ocp/tracking_law.py: tables[]": "the first period's row of a law table",
    "ocp/transcription.py: C": "time columns (node shift c_prev/c/c_next) of the (n_c, K + 2) control array",
    "ocp/transcription.py: groups": "constraint groups: the dynamics group first",
    "ocp/trim.py: bounds": "(low, high) columns of the trim variables' bounds",
    "ocp/trim.py: cond": "the trim condition (speed, flight-path angle, altitude)",
    "ocp/trim.py: health": "the step's health (max residual, rotation drift): the residual",
}


def _literal_indices_in(path, name):
    """{"name: subscripted name": lines} of the literal indices in the file ``path`` (shown as
    ``name``) that are not into a NOT_STATE_OR_CONTROL name."""
    found = {}
    for number, code in code_lines(path):
        for match in LITERAL_SUBSCRIPT.finditer(code):
            subscripted = subscripted_name(code, match)
            if subscripted.split(".")[-1] not in NOT_STATE_OR_CONTROL:
                found.setdefault(f"{name}: {subscripted}", []).append(f"line {number}: {code}")
    return found


def _found_literal_indices():
    """{"path: subscripted name": lines} of the literal indices not into a NOT_STATE_OR_CONTROL name."""
    found = {}
    for path in scanned_files(PACKAGES):
        found.update(_literal_indices_in(path, relative(path)))
    return found


def _assert_literal_indices_listed(found):
    folded = {}
    for key, lines in found.items():
        path = key.split(": ")[0]
        folded.setdefault(path if path in LITERAL_INDICES else key, []).extend(lines)
    assert_listed(folded, LITERAL_INDICES,
                  "literal index (use the layouts or a named output; list anything else with its reason)")


def test_no_literal_state_or_control_index_in_the_packages():
    """Every index into a state, control or step input goes through its layout (StateLayout,
    ControlLayout, StepInputLayout) or a named Function output. A listed name is no state or
    control vector (its reason says what it is)."""
    _assert_literal_indices_listed(_found_literal_indices())


def test_literal_index_rule_catches_a_state_index_in_an_unlisted_module(tmp_path):
    """A new module with a literal index into a state, a control or a step output fails the rule,
    also on a name that is listed for another module (a listing is per module)."""
    probe = tmp_path / "probe.py"
    probe.write_text('"""A probe: x[3:7] in a docstring is no code."""\n'
                     "q = state[3:7]  # the quaternion by position\n"
                     "throttle = controls[:, 0]\n"
                     "x_next = aircraft.step(x, c, c, c)[0]\n"
                     "n = x.shape[0]\n")
    found = _literal_indices_in(probe, "ocp/probe.py")
    assert set(found) == {"ocp/probe.py: state", "ocp/probe.py: controls", "ocp/probe.py: step()"}
    assert "ocp/design_reference.py: controls" in LITERAL_INDICES  # listed there, not here
    with pytest.raises(AssertionError) as failure:
        _assert_literal_indices_listed({**_found_literal_indices(), **found})
    assert all(f"ocp/probe.py: {name}: line" in str(failure.value) for name in ("state", "controls", "step()"))


@pytest.mark.parametrize("code, subscripted", [("p = x[13 + i]", "x"), ("s = self.c[3:9]", "self.c"),
                                               ("r = interval(x, c, c)[0]", "interval()"),
                                               ("v = a[k][2]", "a[]"), ("q = x[ 3 : 7 ]", "x"),
                                               ("u = controls[:, 3]", "controls"), ("p = states[..., 13:]", "states"),
                                               ("d = tr.r[0, 2]", "tr.r"), ("e = X[k, 4 + j]", "X")])
def test_literal_subscript_names_what_it_indexes(code, subscripted):
    code = " ".join(code.split())
    match = LITERAL_SUBSCRIPT.search(code)
    assert match and subscripted_name(code, match) == subscripted
