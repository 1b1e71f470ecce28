"""Regenerate the wing aerofoil parameter files in ``cases/aerofoils/``.

* ``naca0012.json``: quasistatic shape (p0 saturated to [0, 1], smoothly at the fit's 1-deg smoothing:
  docs/model.md) (A..H of lift, drag, moment; w_plus, w_minus) fitted to
  the NACA 0012 360-deg polar of Critzos et al. (TN 3361), delays t1, t2 fitted to the
  Glasgow deep-stall runs (15 +- 10 deg, k 0.01-0.15) with that shape kept fixed
  (normal force cn = cl cos a + cd sin a compared with the measured cn).
* ``naca0012_seed_delays.json``: the same shape with the seed's t1 = 1, t2 = 3.

Run ``python -m gkflight.cases.wing_aerofoil`` (writes both files and prints the numbers).
``--drag-form profile`` fits the drag form with a profile floor (docs/model.md) instead and writes
``naca0012_profile_drag.json``, ``naca0012_profile_drag_seed_delays.json`` and the section the default
aircraft flies, ``naca0012_cfd_delays.json``: that profile-drag shape with t1, t2 fitted to the shipped
CFD c_l loops (``cases/cfd/naca0012_re3e5/records``, k <= 0.70 fitted, k = 1.40 scored) with the shape
held, as ``gkflight cfd-pitching --aircraft-section`` does (docs/cfd.md, docs/identification.md).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gkflight.cases.cfd import CFD_DIR
from gkflight.cases.paths import AEROFOIL_DIR, CRITZOS_POLAR, DEEP_STALL_RUNS, VALIDATION_RUNS
from gkflight.dynamics.aerofoil import AerofoilParameters, thin_symmetric_section
from gkflight.identification.data import read_glasgow_run, read_polar_csv, read_record
from gkflight.identification.quasistatic import fit_quasistatic
from gkflight.identification.transient import identify_delays

__all__ = ["POLAR", "FILE_STEMS", "CFD_RECORDS", "CFD_FIT_MAX_K", "CFD_DELAY_STEM", "cfd_delay_fit", "cfd_delay_section",
           "regenerate_wing_aerofoils", "main"]

POLAR = CRITZOS_POLAR
#: The file stem (and section name) written for each drag form.
FILE_STEMS = {"seed": "naca0012", "profile": "naca0012_profile_drag"}
#: The phase-averaged CFD loops (NACA 0012, Re 3e5, 15 +- 10 deg; docs/cfd.md) the flown delays are fitted to.
CFD_RECORDS = CFD_DIR / "naca0012_re3e5" / "records"
#: Loops up to this reduced frequency are fitted, the rest (k = 1.40) only scored, as in gkflight cfd-pitching.
CFD_FIT_MAX_K = 0.70
#: The section the default aircraft flies: the profile-drag shape with the CFD delays.
CFD_DELAY_STEM = "naca0012_cfd_delays"


def regenerate_wing_aerofoils(out_dir=AEROFOIL_DIR, verbose: bool = False, drag_form: str = "seed"):
    """Identify the NACA 0012 wing section and write both parameter files (``FILE_STEMS[drag_form]``
    with the identified delays, and with ``_seed_delays``); returns (quasistatic fit, transient fit, paths)."""
    stem = FILE_STEMS[drag_form]
    name = stem.replace("_", "-")
    polar = read_polar_csv(POLAR)
    # p0 saturated to [0, 1]: the seed's sigmoid dips to -0.02 in deep stall, which lets the jump
    # between the leading- and trailing-edge attached branches show as a c_l step of ~0.3 at
    # +-90 deg; saturated, that step vanishes and the fit improves (docs/identification.md).  With
    # the fit's smoothing (1 deg) the saturation is smooth, so the shipped section has no kinks.
    quasistatic = fit_quasistatic(polar, base=thin_symmetric_section().replace(clip_p0=True, drag_form=drag_form),
                                  verbose=verbose, name=name)
    if not quasistatic.success:
        raise RuntimeError(quasistatic.message)
    records = [read_glasgow_run(f) for f in DEEP_STALL_RUNS]
    validation = [read_glasgow_run(f) for f in VALIDATION_RUNS]
    transient = identify_delays(records, validation=validation, aerofoil=quasistatic.parameters, verbose=verbose)
    if not transient.success:
        raise RuntimeError(transient.message)
    command = "python -m gkflight.cases.wing_aerofoil" + ("" if drag_form == "seed" else f" --drag-form {drag_form}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    identified = quasistatic.parameters.replace(
        t1=round(transient.t1, 4), t2=round(transient.t2, 4), name=name,
        description=(f"NACA 0012{'' if drag_form == 'seed' else ', profile drag form'}: quasistatic shape fitted to "
                     f"Critzos et al. NACA TN 3361 (Re 1.8e6, 360 deg; "
                     f"rms cl {quasistatic.rms['lift']:.4f}, cd {quasistatic.rms['drag']:.4f}, "
                     f"cm {quasistatic.rms['moment']:.4f}); t1, t2 fitted to Glasgow runs 11012332/432/702/802 "
                     f"(15 +- 10 deg, k 0.01-0.15, Re 1.4e6, normal force): t1 {transient.t1:.3f} "
                     f"[{transient.t1_interval[0]:.3f}, {transient.t1_interval[1]:.3f}], t2 {transient.t2:.3f} "
                     f"[{transient.t2_interval[0]:.3f}, {transient.t2_interval[1]:.3f}] (95%). "
                     f"Regenerate: {command}"))
    seed = identified.replace(t1=1.0, t2=3.0, name=f"{name}-seed-delays",
                              description=f"NACA 0012 quasistatic shape as {stem}.json, with the seed's delays "
                                          f"t1 = 1, t2 = 3 (Pons and Cirak, 2-D CFD at Re 3e5). Regenerate: {command}")
    paths = (identified.save_json(out / f"{stem}.json"), seed.save_json(out / f"{stem}_seed_delays.json"))
    if drag_form == "profile":
        _, flown = cfd_delay_section(seed, f"{stem}_seed_delays.json", command, verbose=verbose)
        paths += (flown.save_json(out / f"{CFD_DELAY_STEM}.json"),)
    return quasistatic, transient, paths


def cfd_delay_fit(shape: AerofoilParameters, verbose: bool = False):
    """t1, t2 fitted to the CFD c_l loops at k <= ``CFD_FIT_MAX_K`` (the k = 1.40 loop scored) with the
    quasistatic shape of ``shape`` held (a TransientFit).  The same fit as ``gkflight identify-transient
    --aerofoil FILE --target lift`` on those records, and as ``gkflight cfd-pitching --aircraft-section``."""
    records = [read_record(f) for f in sorted(CFD_RECORDS.glob("*.csv"))]
    fitted = [r for r in records if r.reduced_frequency <= CFD_FIT_MAX_K]
    scored = [r for r in records if r.reduced_frequency > CFD_FIT_MAX_K]
    fit = identify_delays(fitted, validation=scored, aerofoil=shape, target="lift", verbose=verbose)
    if not fit.success:
        raise RuntimeError(fit.message)
    return fit


def cfd_delay_section(shape: AerofoilParameters, shape_file: str, command: str, verbose: bool = False):
    """(:func:`cfd_delay_fit` of ``shape``, ``shape`` with those delays and a description naming
    ``shape_file`` and the regeneration ``command``)."""
    fit = cfd_delay_fit(shape, verbose=verbose)
    scores = "; ".join(f"k {s.reduced_frequency:.3f} ({s.role}) {s.rms_gk:.3f} against {s.rms_quasistatic:.3f}"
                       for s in fit.scores)
    flown = shape.replace(
        t1=round(fit.t1, 4), t2=round(fit.t2, 4), name=CFD_DELAY_STEM.replace("_", "-"),
        description=(f"NACA 0012 wing section the default aircraft flies: the profile-drag quasistatic shape of "
                     f"{shape_file} (Critzos et al. NACA TN 3361) with t1 {fit.t1:.3f} [{fit.t1_interval[0]:.3f}, "
                     f"{fit.t1_interval[1]:.3f}], t2 {fit.t2:.3f} [{fit.t2_interval[0]:.3f}, {fit.t2_interval[1]:.3f}] "
                     f"(95%) fitted to the shipped CFD c_l loops (cases/cfd/naca0012_re3e5/records: 2-D URANS, Re 3e5, "
                     f"15 +- 10 deg) at k <= {CFD_FIT_MAX_K:g} with this shape held, the k = 1.40 loop only scored "
                     f"(rms c_l GK against quasistatic: {scores}). Regenerate: {command}"))
    return fit, flown


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--verbose", action="store_true", help="show IPOPT's output")
    parser.add_argument("--drag-form", choices=tuple(FILE_STEMS), default="seed",
                        help="drag form of the fit (docs/model.md); 'profile' writes naca0012_profile_drag*.json "
                             "and naca0012_cfd_delays.json (the section the default aircraft flies)")
    args = parser.parse_args()
    quasistatic, transient, paths = regenerate_wing_aerofoils(verbose=args.verbose, drag_form=args.drag_form)
    print("quasistatic rms:", {k: round(v, 4) for k, v in quasistatic.rms.items()},
          "max:", {k: round(v, 4) for k, v in quasistatic.max_error.items()})
    print(f"t1 = {transient.t1:.3f} {transient.t1_interval}, t2 = {transient.t2:.3f} {transient.t2_interval}")
    for s in transient.scores:
        print(f"  {s.name} ({s.role}, k {s.reduced_frequency:.3f}): rms GK {s.rms_gk:.4f}, quasistatic "
              f"{s.rms_quasistatic:.4f}")
    print("wrote", *paths)
    return 0


if __name__ == "__main__":
    sys.exit(main())
