"""The Taylor drive (``gk_drive = "taylor"``, the default) is unchanged bitwise by the lagged-angle
drives: the loops study (GK + added mass), the transient identification's rollout of a CFD record
and three steps of the default aircraft give exactly the numbers recorded on main (cf11cd9) before
the drives were added (``taylor_drive_reference.json``, written by :func:`_taylor_numbers`)."""
import json
from pathlib import Path

import numpy as np

from gkflight.cases.cfd import CFD_DIR
from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.cases.studies.loops import run_loops
from gkflight.dynamics.aerofoil import AerofoilParameters
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.dynamics.layouts import CONTROLS
from gkflight.identification.data import read_record
from gkflight.identification.transient import SectionModel, rollout_record

REFERENCE = Path(__file__).with_name("taylor_drive_reference.json")
SHIPPED = CFD_DIR / "naca0012_re3e5"


def _taylor_numbers() -> dict:
    params = AerofoilParameters.load_json(SHIPPED / "naca0012_cfd_delays.json")
    assert params.gk_drive == "taylor"
    out = {}
    result = run_loops(params, (0.35, 1.4), steps_per_cycle=256, added_mass=True)
    out["loops_cl"] = [float(v) for h in result.histories for v in h.cl[::32]]
    out["loops_p"] = [float(v) for h in result.histories for v in h.p[::32]]
    record = sorted((read_record(p) for p in (SHIPPED / "records").glob("*.csv")), key=lambda r: r.reduced_frequency)[1]
    p, c = rollout_record(record, SectionModel(params, "lift", added_mass=True), params)
    out["rollout_p"] = [float(v) for v in p[::16]]
    out["rollout_c"] = [float(v) for v in c[::16]]
    aircraft = build_aircraft(DEFAULT_AIRCRAFT)
    x = aircraft.level_flight_state(15.0, pitch=0.08)
    control = CONTROLS.symmetric(throttle=0.1, elevator=-0.02)
    for _ in range(3):
        x = np.array(aircraft.step(x=x, c_prev=control, c=control, c_next=control)["x_next"]).ravel()
    out["aircraft_x"] = [float(v) for v in x]
    return out


def test_the_taylor_drive_gives_mains_numbers_bitwise():
    reference = json.loads(REFERENCE.read_text())
    now = _taylor_numbers()
    assert now.keys() == reference.keys()
    for key, values in reference.items():
        assert now[key] == values, key  # exact float equality, every entry
