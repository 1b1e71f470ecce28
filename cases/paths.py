"""Where the shipped case files live (inside the installed ``cases`` package)."""
from __future__ import annotations

from pathlib import Path

__all__ = ["CASES_DIR", "DATA_DIR", "AEROFOIL_DIR", "AIRCRAFT_DIR", "SCHEDULE_DIR", "TRANSIENT_DIR", "GLASGOW_INDEX",
           "CRITZOS_POLAR", "DEFAULT_AIRCRAFT", "LIFTING_LINE_AIRCRAFT", "PITCH_UP_SCHEDULE", "glasgow_run_file", "DEEP_STALL_RUNS",
           "VALIDATION_RUNS", "DEFAULT_AEROFOIL", "IDENTIFIED_AEROFOIL", "load_aerofoil"]

CASES_DIR = Path(__file__).resolve().parent
DATA_DIR = CASES_DIR / "data"
AEROFOIL_DIR = CASES_DIR / "aerofoils"
AIRCRAFT_DIR = CASES_DIR / "aircraft"
SCHEDULE_DIR = CASES_DIR / "schedules"
TRANSIENT_DIR = DATA_DIR / "transient"
#: The run index of the Glasgow dynamic-stall database (frequency, speed, Re of every run).
GLASGOW_INDEX = TRANSIENT_DIR / "glasgow_runs_index.csv"

#: The NACA 0012 360-deg polar of Critzos et al. (TN 3361): the quasistatic identification data.
CRITZOS_POLAR = DATA_DIR / "quasistatic" / "naca0012_critzos_tn3361.csv"
#: The default aircraft case file (the 1.4 m demonstrator of docs/aircraft.md).
DEFAULT_AIRCRAFT = AIRCRAFT_DIR / "default.toml"
#: The default aircraft with the unsteady lifting line (a variant of ``DEFAULT_AIRCRAFT``).
LIFTING_LINE_AIRCRAFT = AIRCRAFT_DIR / "lifting_line.toml"
#: The pitch-up manoeuvre every flight study and benchmark flies unless told otherwise.
PITCH_UP_SCHEDULE = SCHEDULE_DIR / "pitch_up.json"


def glasgow_run_file(run) -> Path:
    """The shipped CSV of Glasgow run ``run`` (e.g. 11012332)."""
    return TRANSIENT_DIR / f"glasgow_naca0012_{run}.csv"


#: Glasgow deep-stall runs 15 +- 10 deg at k = 0.010, 0.050, 0.100, 0.151 (the delay fit) and
#: the light-stall and attached runs only scored (validation).
DEEP_STALL_RUNS = tuple(glasgow_run_file(run) for run in (11012332, 11012432, 11012702, 11012802))
VALIDATION_RUNS = tuple(glasgow_run_file(run) for run in (11012692, 11012672))

#: The section the single-aerofoil studies (``gkflight loops``, the loops stage of ``paper``) use
#: unless told otherwise: the NACA 0012 quasistatic shape identified from the Critzos 360-deg
#: polar (the seed's drag form) with the seed's delays t1 = 1, t2 = 3, whose loops are the seed's
#: figures.  The default aircraft flies ``naca0012_cfd_delays.json`` (profile drag form, delays
#: fitted to the CFD loops at Re 3e5; its case file names it); ``naca0012.json`` holds the delays
#: identified from the Glasgow runs (Re 1.4e6, k <= 0.15); see docs/identification.md.
DEFAULT_AEROFOIL = AEROFOIL_DIR / "naca0012_seed_delays.json"
IDENTIFIED_AEROFOIL = AEROFOIL_DIR / "naca0012.json"


def load_aerofoil(path=None):
    """Aerofoil parameters from ``path``; the shipped default when None.

    Falls back to :func:`gkflight.dynamics.aerofoil.thin_symmetric_section` only if the shipped
    default file is absent (a development checkout before identification was run).
    """
    from gkflight.dynamics.aerofoil import AerofoilParameters, thin_symmetric_section

    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"aerofoil parameter file not found: {path}")
        return AerofoilParameters.load_json(path)
    if DEFAULT_AEROFOIL.is_file():
        return AerofoilParameters.load_json(DEFAULT_AEROFOIL)
    return thin_symmetric_section()
