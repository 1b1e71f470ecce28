"""Where the shipped case files live (inside the installed ``cases`` package)."""
from __future__ import annotations

from pathlib import Path

CASES_DIR = Path(__file__).resolve().parent
DATA_DIR = CASES_DIR / "data"
AEROFOIL_DIR = CASES_DIR / "aerofoils"
AIRCRAFT_DIR = CASES_DIR / "aircraft"

#: The wing section every study uses unless told otherwise (identified NACA 0012).
DEFAULT_AEROFOIL = AEROFOIL_DIR / "naca0012.json"


def load_aerofoil(path=None):
    """Aerofoil parameters from ``path``; the shipped default when None.

    Falls back to :func:`dynamics.aerofoil.thin_symmetric_section` only if the shipped
    default file is absent (a development checkout before identification was run).
    """
    from dynamics.aerofoil import AerofoilParameters, thin_symmetric_section

    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"aerofoil parameter file not found: {path}")
        return AerofoilParameters.load_json(path)
    if DEFAULT_AEROFOIL.is_file():
        return AerofoilParameters.load_json(DEFAULT_AEROFOIL)
    return thin_symmetric_section()
