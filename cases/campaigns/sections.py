"""Identification uncertainty of the shipped wing sections, for the dispersions of campaigns.

Writes ``cases/dispersions/sections/<section name>.json`` for the shipped NACA 0012 sections:

* ``shape_names``, ``shape``, ``shape_covariance``: the Gauss-Newton covariance of the
  quasistatic shape (A..H of lift, drag, moment; w_plus, w_minus) on the Critzos polar it was
  fitted to (:func:`gkflight.identification.quasistatic.shape_covariance`);
* for ``naca0012`` (delays fitted to the Glasgow deep-stall runs) and ``naca0012_cfd_delays``
  (the profile-drag shape the default aircraft flies, delays fitted to the shipped CFD c_l loops:
  :func:`gkflight.cases.wing_aerofoil.cfd_delay_fit`) also ``t1``, ``t2`` and
  ``delay_covariance``, the Gauss-Newton covariance of that fit
  (:func:`gkflight.identification.transient.identify_delays`, the shape kept fixed).
  ``naca0012_seed_delays`` flies the seed's delays, which have no fit and no covariance.

Run ``python -m gkflight.cases.campaigns.sections`` after the sections are regenerated
(``python -m gkflight.cases.wing_aerofoil`` and ``--drag-form profile``); the dispersions check
the recorded values against the flown section and ask for this when they differ.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from gkflight.cases.campaigns.dispersions import SECTIONS_DIR
from gkflight.cases.paths import CASES_DIR, CRITZOS_POLAR, DEEP_STALL_RUNS, VALIDATION_RUNS, AEROFOIL_DIR
from gkflight.cases.wing_aerofoil import CFD_DELAY_STEM, CFD_FIT_MAX_K, cfd_delay_fit
from gkflight.dynamics.aerofoil import AerofoilParameters
from gkflight.identification.data import read_glasgow_run, read_polar_csv
from gkflight.identification.quasistatic import pack, shape_covariance
from gkflight.identification.transient import identify_delays

__all__ = ["section_uncertainty_record", "regenerate", "main"]


def section_uncertainty_record(section: AerofoilParameters, polar, delay_fit=None,
                               delay_data: str = "Glasgow deep-stall runs") -> dict:
    """The record of ``section``: its shape covariance on ``polar``, and with ``delay_fit`` the
    covariance of its delays (fitted to ``delay_data``)."""
    names = tuple(polar.coefficients())
    shape = shape_covariance(polar, section)
    source = Path(polar.source).resolve()
    # the polar by its place in the package, not by the absolute path of one checkout
    source = str(source.relative_to(CASES_DIR.parent)) if source.is_relative_to(CASES_DIR.parent) else str(source)
    record = {"section": section.name, "polar": source, "shape_names": list(shape.names),
              "shape": pack(section, names).tolist(), "shape_covariance": shape.covariance.tolist(),
              "shape_residual_std": shape.residual_std}
    if delay_fit is not None:
        record.update({"t1": section.t1, "t2": section.t2, "delay_covariance": delay_fit.covariance.tolist(),
                       "delay_fit": f"{delay_data}, t1 {delay_fit.t1:.4f}, t2 {delay_fit.t2:.4f}"})
    return record


def regenerate(out_dir=SECTIONS_DIR) -> list:
    polar = read_polar_csv(CRITZOS_POLAR)
    identified = AerofoilParameters.load_json(AEROFOIL_DIR / "naca0012.json")
    seed = AerofoilParameters.load_json(AEROFOIL_DIR / "naca0012_seed_delays.json")
    fit = identify_delays([read_glasgow_run(f) for f in DEEP_STALL_RUNS],
                          validation=[read_glasgow_run(f) for f in VALIDATION_RUNS], aerofoil=identified)
    if not fit.success:
        raise RuntimeError(fit.message)
    flown = AerofoilParameters.load_json(AEROFOIL_DIR / f"{CFD_DELAY_STEM}.json")
    cfd = (cfd_delay_fit(flown), f"CFD c_l loops (Re 3e5, 15 +- 10 deg, k <= {CFD_FIT_MAX_K:g})")
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for section, (delays, data) in ((identified, (fit, "Glasgow deep-stall runs")), (seed, (None, "")),
                                    (flown, cfd)):
        path = out_dir / f"{section.name}.json"
        record = section_uncertainty_record(section, polar, delays, data)
        path.write_text(json.dumps(record, indent=1) + "\n")
        written.append(path)
    return written


def main() -> int:
    for path in regenerate():
        print("wrote", path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
