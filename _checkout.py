"""Map the installed names gkflight.dynamics, gkflight.cases, ... onto this checkout's folders.

Installed (``pip install .``), setuptools' package-dir puts dynamics/, identification/, ocp/
and cases/ under the one package ``gkflight``. From a source checkout (tests, benchmarks),
importing this module makes ``gkflight`` a namespace package whose path is the repository
root, so ``import gkflight.dynamics.aircraft`` reads ``dynamics/aircraft.py`` of the checkout,
even when another copy is installed. Not installed itself.
"""
import sys
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parent

if getattr(sys.modules.get("gkflight"), "__path__", None) != [str(ROOT)]:
    for name in [m for m in sys.modules if m == "gkflight" or m.startswith("gkflight.")]:
        del sys.modules[name]
    package = types.ModuleType("gkflight", "gkflight, mapped onto the checkout at " + str(ROOT))
    package.__path__ = [str(ROOT)]
    sys.modules["gkflight"] = package
