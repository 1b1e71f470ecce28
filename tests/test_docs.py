"""The docs cite code that exists: every dotted ``gkflight.*`` name in docs/*.md and README.md
imports (a module, or an attribute of one), and so do the short forms the pages use
(`cases.studies.paper.run_paper`, `of.run_case` for the OpenFOAM package, `CONTROLS.joints`,
`variational.check_health`: a module named by its file name, when that name is one module's);
every package path cited in backticks (`dynamics/cache.py`, `identification/openfoam/`) exists;
every test path cited in a page or a package docstring (tests/ocp/test_trim.py, with or without
``::test_name``) exists. A renamed or moved identifier fails here until the page that cites it is updated."""
import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted(ROOT.glob("docs/*.md")) + [ROOT / "README.md"]
SPAN = re.compile(r"(?<!`)`([^`\n]+)`(?!`)")
DOTTED = re.compile(r"\bgkflight(?:\.[A-Za-z_]\w*)+")
SHORT = re.compile(r"^(?:dynamics|ocp|identification|cases)(?:\.[A-Za-z_]\w*)+$")
PATH = re.compile(r"^(?:dynamics|ocp|identification|cases)/[\w/.*\-]+$")
FILE_NAME = re.compile(r"\.(?:csv|json|npz|png|html|acmi|toml|md|txt|dat)$")
#: short names the pages use inside code spans, and the objects they stand for
ALIASES = {"of": "gkflight.identification.openfoam", "CONTROLS": "gkflight.dynamics.aircraft.CONTROLS"}
ALIAS = re.compile(r"\b(" + "|".join(ALIASES) + r")\.([A-Za-z_]\w*)")
MODULE_ATTRIBUTE = re.compile(r"(?<![\w.])([a-z_]\w*)\.([A-Za-z_]\w*)")
#: module file names the pages also use for objects (`aircraft.step` is an Aircraft's, `loops.png` a file)
NOT_MODULES = {"aircraft", "problem", "controls", "flight", "loops", "data", "case", "mesh", "results", "schedule",
               "tracking", "view", "replay", "report", "paper", "trim", "cache", "parameters", "sections"}
#: a cited test file or folder, optionally with one of its tests: tests/ocp/test_cobra_gk.py::test_x
TEST_PATH = re.compile(r"\btests/[\w/.\-]*[\w/](?:::\w+)?")
#: the pages and the package and benchmark sources (their docstrings cite tests too)
CITING = PAGES + sorted(path for package in ("dynamics", "ocp", "identification", "cases", "benchmarks")
                        for path in (ROOT / package).rglob("*.py"))
EXTENSIONS = {"csv", "json", "npz", "png", "html", "acmi", "toml", "md", "txt", "dat", "py", "so", "c"}


def _modules_by_file_name() -> dict:
    """{file name: gkflight module} of the modules whose file name no other module has."""
    files = [p for package in ("dynamics", "ocp", "identification", "cases") for p in (ROOT / package).rglob("*.py")
             if p.name != "__init__.py" and not p.stem.startswith("_")]
    stems = [p.stem for p in files]
    return {p.stem: ".".join(("gkflight",) + p.relative_to(ROOT).with_suffix("").parts) for p in files
            if stems.count(p.stem) == 1 and p.stem not in NOT_MODULES}


MODULES = _modules_by_file_name()


def resolves(name: str) -> bool:
    """True if the longest importable module prefix of ``name`` has the rest as attributes."""
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:n]))
        except ModuleNotFoundError:
            continue
        for attr in parts[n:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def cited(page: Path) -> tuple:
    """(dotted names, package paths) that ``page`` cites."""
    text = page.read_text()
    names = {m.rstrip(".") for m in DOTTED.findall(text)}
    paths = set()
    for span in (s.strip() for s in SPAN.findall(text)):
        if SHORT.match(span) and not FILE_NAME.search(span):
            names.add("gkflight." + span)
        if PATH.match(span):
            paths.add(span.rstrip("/"))
        names |= {f"{ALIASES[alias]}.{attr}" for alias, attr in ALIAS.findall(span)}
        names |= {f"{MODULES[module]}.{attr}" for module, attr in MODULE_ATTRIBUTE.findall(span)
                  if module in MODULES and attr not in EXTENSIONS}
    return names, paths


def test_the_checks_catch_a_missing_name(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("`gkflight.dynamics.aircraft.no_such_name`, `of.mesh_convergence`, `CONTROLS.theta`, "
                    "`ocp/no_such_module.py`, `cases.csv`, `CONTROLS.joints`, `variational.W_SLICE`, "
                    "`variational.OMEGA_SLICE`, `aircraft.step`, `fast_rollout.png`\n")
    names, paths = cited(page)
    assert {name for name in names if not resolves(name)} == {
        "gkflight.dynamics.aircraft.no_such_name", "gkflight.identification.openfoam.mesh_convergence",
        "gkflight.dynamics.aircraft.CONTROLS.theta", "gkflight.dynamics.variational.W_SLICE"}
    assert paths == {"ocp/no_such_module.py"} and not list(ROOT.glob("ocp/no_such_module.py"))


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_cited_name_and_path_exists(page):
    names, paths = cited(page)
    missing = sorted(name for name in names if not resolves(name))
    missing += sorted(path for path in paths if not any(ROOT.glob(path)))
    assert not missing, f"{page.name} cites what does not exist: {', '.join(missing)}"


def missing_test_paths(text: str) -> list:
    """The tests/... paths (and ::test names) cited in ``text`` that do not exist."""
    missing = []
    for cited_path in sorted(set(TEST_PATH.findall(text))):
        path, _, test = cited_path.partition("::")
        target = ROOT / path.rstrip(".")
        if not target.exists():
            missing.append(cited_path)
        elif test and not re.search(rf"^\s*def {test}\(", target.read_text(), re.MULTILINE):
            missing.append(cited_path)
    return missing


def test_the_test_path_check_catches_a_moved_test():
    text = ("(tests/test_trim.py), `tests/ocp/test_trim.py`, tests/ocp/, tests/helpers/source_rules.py, "
            "`tests/ocp/test_tracking.py::test_bad_input_is_named`, "
            "tests/ocp/test_trim.py::no_such_test.")
    assert missing_test_paths(text) == ["tests/ocp/test_trim.py::no_such_test", "tests/test_trim.py"]


def test_every_cited_test_path_exists():
    missing = [f"{source.relative_to(ROOT)}: {path}" for source in CITING for path in missing_test_paths(source.read_text())]
    assert not missing, "cited tests that do not exist (tests live in tests/<package>/):\n" + "\n".join(missing)
