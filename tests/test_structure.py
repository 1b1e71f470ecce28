"""Structure (issue 8 items 9, 13): the layouts are the only source of indices, and the core
packages do not reach into ``cases``.

* Physics does not depend on the order of the strip sets: an aircraft whose strip sets are
  built in reverse order (fin, tail, right wing, left wing) flies an asymmetric manoeuvre
  exactly as the shipped order does, strip by strip (matched by name).  Any code that took a
  wing's side or joints from its position in the strip list (rather than the set's stored
  ``wing_index``/``side``), or a p/alpha column from a fixed offset, fails this.
* Source scans: ``dynamics/`` imports neither ``cases``, ``ocp`` nor ``identification``, and
  ``identification/`` not ``cases`` (absolute or relative imports, parsed with ``ast``); neither
  uses ``__file__`` (so neither builds a path into ``cases/``); ``dynamics/aircraft.py`` has no
  literal index into a state, control or Function output (``x[13 + i]``, ``c[3:9]``, ``out[2]``).
"""
import ast
import math
import re
from pathlib import Path

import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics import aircraft as aircraft_module
from gkflight.dynamics import simulate as sim
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.dynamics.schedule import ControlSchedule
from gkflight.ocp.trim import level_flight_start

ROOT = Path(__file__).resolve().parent.parent


def _fly(aircraft, duration=0.4):
    """Level flight at 15 m/s, then a left-dihedral, rudder and elevator input (asymmetric, stalls)."""
    x0, trim = level_flight_start(aircraft, 15.0)
    elevator = math.degrees(trim[1])
    schedule = ControlSchedule.from_columns(
        {"time_s": [0.0, 0.05, 0.25, 0.4], "throttle": [trim[0]] * 4,
         "elevator_deg": [elevator, elevator, -28.0, -28.0], "rudder_deg": [0.0, 0.0, 12.0, 12.0],
         "incidence_deg": [0.0, 0.0, 30.0, 30.0], "dihedral_left_deg": [0.0, 0.0, 25.0, 25.0]},
        "<structure test>")
    return x0, sim.simulate(aircraft, x0, schedule, duration)


def test_reversed_strip_set_order_gives_the_same_flight(default_aircraft, monkeypatch):
    shipped = default_aircraft("gk", 2e-3)
    x0_a, a = _fly(shipped)
    shipped_order = aircraft_module.build_strips
    monkeypatch.setattr(aircraft_module, "build_strips", lambda config: tuple(reversed(shipped_order(config))))
    reordered = build_aircraft(DEFAULT_AIRCRAFT, aero="gk", h=2e-3)
    assert reordered.strip_names[0].startswith("vertical_tail") and reordered.strip_names != shipped.strip_names
    x0_b, b = _fly(reordered)
    order = [reordered.strip_index(name) for name in shipped.strip_names]  # shipped column j -> reordered column
    layout = shipped.state_layout
    np.testing.assert_allclose(x0_b[layout.base], x0_a[layout.base], rtol=0, atol=1e-12)
    np.testing.assert_allclose(x0_b[reordered.state_layout.p][order], x0_a[layout.p], rtol=0, atol=1e-12)
    assert np.ptp(a.euler_deg[:, 2]) > 1.0 and np.degrees(np.abs(a.alpha)).max() > 25  # rolls, stalls
    for name in ("r", "q", "v_half", "omega_half", "com"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=1e-10, err_msg=name)
    for name in ("p", "alpha", "U", "alpha_rate"):
        np.testing.assert_allclose(getattr(b, name)[:, order], getattr(a, name), rtol=0, atol=1e-9, err_msg=name)
    np.testing.assert_array_equal(np.array(reordered.valid_alpha_bounds)[:, order], np.array(shipped.valid_alpha_bounds))


def _python_files(package):
    return sorted((ROOT / package).rglob("*.py"))


#: (package, packages it must not import): dynamics is the core, identification sits on it.
LAYERS = [("dynamics", ("cases", "ocp", "identification")), ("identification", ("cases",))]


def _imported_packages(tree):
    """(line, first gkflight subpackage) of every import: absolute ``gkflight.x`` or relative ``..x``."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "gkflight" and len(parts) > 1:
                    yield node.lineno, parts[1]
        elif isinstance(node, ast.ImportFrom):
            parts = (node.module or "").split(".")
            if node.level == 0 and parts[0] == "gkflight":
                yield from ((node.lineno, name) for name in (parts[1:2] or [a.name for a in node.names]))
            elif node.level >= 2:  # from ..x import y / from .. import x: a sibling package
                yield from ((node.lineno, name) for name in (parts[:1] if parts[0] else [a.name for a in node.names]))


@pytest.mark.parametrize("package, forbidden", LAYERS)
def test_core_packages_do_not_reach_into_cases(package, forbidden):
    """No import of a higher layer (gkflight.cases, ...; absolute or relative) and no path built
    from ``__file__`` (the only way a package finds files beside it, e.g. in cases/)."""
    offenders = []
    for path in _python_files(package):
        tree = ast.parse(path.read_text())
        where = path.relative_to(ROOT)
        offenders += [f"{where}:{line}: imports {name}" for line, name in _imported_packages(tree) if name in forbidden]
        offenders += [f"{where}:{node.lineno}: uses __file__" for node in ast.walk(tree)
                      if isinstance(node, ast.Name) and node.id == "__file__"]
    assert not offenders, f"{package} reaches into a higher layer:\n" + "\n".join(offenders)


@pytest.mark.parametrize("code, found", [("from gkflight.cases.paths import X", "cases"),
                                         ("from gkflight import cases", "cases"),
                                         ("import gkflight.ocp.nlp", "ocp"),
                                         ("from ..cases import paths", "cases"),
                                         ("from .. import ocp", "ocp"),
                                         ("from . import quaternion", None),
                                         ("from .aerofoil import p0", None)])
def test_import_scan_sees_every_form(code, found):
    names = [name for _, name in _imported_packages(ast.parse(code))]
    assert names == ([found] if found else [])


def _code_lines(path):
    """(line number, code) of a Python file: docstrings and comments removed, strings blanked."""
    import io
    import tokenize

    kept = {}
    tokens = tokenize.generate_tokens(io.StringIO(path.read_text()).readline)
    previous = None
    for token in tokens:
        if token.type == tokenize.COMMENT:
            continue
        if token.type == tokenize.STRING and previous in (None, tokenize.INDENT, tokenize.DEDENT,
                                                          tokenize.NEWLINE, tokenize.NL):
            previous = token.type
            continue  # a docstring (a string statement)
        if token.type not in (tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT):
            # strings (messages, f-strings) count as one opaque token
            kept.setdefault(token.start[0], []).append("''" if token.type == tokenize.STRING else token.string)
        previous = token.type
    return [(number, " ".join(parts)) for number, parts in sorted(kept.items())]


#: A subscript with an integer literal first: x[13 + i], c[3 : 9], u[9 : ...], out[2], [0 : 6].
LITERAL_INDEX = re.compile(r"(\w|\)|\])\s*\[\s*\d+\s*(\]|:|\+|\*|-)")


def test_no_literal_state_or_control_index_in_aircraft():
    offenders = [f"aircraft.py:{n}: {code}" for n, code in _code_lines(ROOT / "dynamics" / "aircraft.py")
                 if LITERAL_INDEX.search(code)]
    assert not offenders, "literal index (use StateLayout/ControlLayout/StepInputLayout or a named output):\n" + \
        "\n".join(offenders)


@pytest.mark.parametrize("code", ["p = x[13 + i]", "s = c[3:9]", "f = out[2]", "u[9:9 + n_p]",
                                  "r = interval(x, c, c)[0]", "q = x[ 3 : 7 ]"])
def test_literal_index_pattern_catches_the_old_forms(code):
    assert LITERAL_INDEX.search(" ".join(code.split()))


@pytest.mark.parametrize("code", ["x[layout.p]", "u[inputs.alpha_prev]", "alpha[..., columns]",
                                  "ca.DM([1, 0, 0, 0])", "strip_set.chord_m[j]", "np.zeros(13)"])
def test_literal_index_pattern_passes_named_forms(code):
    assert not LITERAL_INDEX.search(code)
