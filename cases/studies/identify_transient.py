"""Study ``gkflight identify-transient``: GK delays t1, t2 from pitching time histories.

Writes ``summary.json`` (t1, t2, 95% intervals, rms per fit and validation record, error
against reduced frequency), ``aerofoil.json`` (section model with the fitted delays),
``loops.csv`` and the figures ``loops.png`` (one panel per record: measured loop, GK fit,
quasistatic curve; Figs 3.5-3.8) and ``error_vs_k.png``.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from gkflight.cases.paths import DEEP_STALL_RUNS, GLASGOW_INDEX, VALIDATION_RUNS
from gkflight.cases.studies.arguments import count, positive
from gkflight.cases.studies.run_folder import (moved, output_folder, save_figure, use_headless_backend, write_json,
                                   write_parameters_if_converged)
from gkflight.dynamics.aerofoil import GK_DRIVES, AerofoilParameters
from gkflight.identification.data import ArgumentError, TimeHistory, read_record
from gkflight.identification.transient import (TransientFit, identify_delays, measured_target, quasistatic_prediction,
                                               rollout_record)

__all__ = ["COMMAND", "HELP", "DEFAULT_RECORDS", "DEFAULT_VALIDATION", "FLAGS", "IdentifyTransientResult",
           "plot_loops", "plot_error_vs_k", "identify_transient", "add_arguments", "run"]

COMMAND = "identify-transient"
HELP = "identify the GK delays t1, t2 from pitching-aerofoil time histories"
DEFAULT_RECORDS = DEEP_STALL_RUNS  # deep stall (fit)
DEFAULT_VALIDATION = VALIDATION_RUNS  # light stall, attached (scored only)
TARGET_SYMBOL = {"normal": "c_n", "lift": "c_l"}
#: The command-line flag of each Python argument an error may name (ArgumentError.with_flags).
FLAGS = {"semichord": "--semichord-m", "airspeed": "--airspeed-m-s", "frequency_hz": "--frequency-hz",
         "check_radians=False": "--no-radians-check"}


@dataclass(frozen=True)
class IdentifyTransientResult:
    fit: TransientFit
    records: tuple[TimeHistory, ...]
    validation: tuple[TimeHistory, ...]
    files: dict


def plot_loops(fit: TransientFit, records, validation):
    import matplotlib.pyplot as plt

    everything = [(r, "fit") for r in records] + [(r, "validation") for r in validation]
    columns = min(3, len(everything))
    rows = int(np.ceil(len(everything) / columns))
    figure, axes = plt.subplots(rows, columns, figsize=(4.5 * columns, 3.6 * rows), squeeze=False)
    scores = {(s.name, s.role): s for s in fit.scores}
    for ax, (record, role) in zip(axes.ravel(), everything):
        _, gk = rollout_record(record, fit.model, fit.parameters, fit.record_cycles(record))
        order = np.argsort(record.alpha)
        quasistatic = quasistatic_prediction(record, fit.quasistatic_model or fit.model)
        closed = np.append(np.arange(len(record.alpha)), 0)
        ax.plot(record.alpha_deg[closed], measured_target(record, fit.model.target)[closed], "k-", lw=1.2,
                label="measured")
        ax.plot(record.alpha_deg[closed], gk[closed], "C3-", lw=1.2,
                label="GK + added mass fit" if fit.model.added_mass else "GK fit")
        ax.plot(record.alpha_deg[order], quasistatic[order], "C0--", lw=1, label="quasistatic")
        s = scores[(record.name, role)]
        k = f"k = {record.reduced_frequency:.3f}" if record.reduced_frequency is not None else ""
        ax.set_title(f"{record.name.split('_')[-1]} ({role}) {k}\nrms GK {s.rms_gk:.3f}, quasistatic "
                     f"{s.rms_quasistatic:.3f}", fontsize=9)
        ax.set_xlabel("alpha (deg)")
        ax.set_ylabel(TARGET_SYMBOL[fit.model.target])
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(everything):]:
        ax.set_visible(False)
    axes[0, 0].legend(fontsize=8)
    figure.suptitle(f"GK fit: t1 = {fit.t1:.3g}, t2 = {fit.t2:.3g} (semichords)")
    figure.tight_layout()
    return figure


def plot_error_vs_k(fit: TransientFit):
    import matplotlib.pyplot as plt

    figure, ax = plt.subplots(figsize=(6, 4))
    for role, marker in (("fit", "o"), ("validation", "s")):
        chosen = [s for s in fit.scores if s.role == role and s.reduced_frequency is not None]
        if not chosen:
            continue
        k = [s.reduced_frequency for s in chosen]
        ax.plot(k, [s.rms_gk for s in chosen], marker, color="C3", label=f"GK ({role})")
        ax.plot(k, [s.rms_quasistatic for s in chosen], marker, color="C0", mfc="none", label=f"quasistatic ({role})")
    ax.set_xlabel("reduced frequency k = omega b / U")
    ax.set_ylabel(f"rms error of {TARGET_SYMBOL[fit.model.target]}")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    return figure


def identify_transient(record_files=DEFAULT_RECORDS, out_dir="identify_transient_out", *, validation_files=(),
                       aerofoil_file=None, target: str = "normal", joint: bool = True, verbose: bool = True,
                       figures: bool = True, max_iter: int = 200, record_options: dict | None = None,
                       overwrite: bool = False, added_mass: bool = False,
                       gk_drive: str | None = None) -> IdentifyTransientResult:
    """Fit t1, t2 to ``record_files`` (scores ``validation_files``) and write the outputs.

    ``added_mass``: the model adds Theodorsen's non-circulatory load of each record's motion
    (pitch about the quarter chord; :mod:`gkflight.identification.transient`), and the written
    aerofoil.json says so (``"added_mass": true``).  ``gk_drive`` (None: the aerofoil file's, "taylor"
    for a re-identified section) is the lag's drive fitted with and written (docs/model.md).

    ``record_options`` (semichord, airspeed, frequency_hz, check_radians) override the sidecar
    metadata of generic records (:func:`gkflight.identification.data.read_record`).

    If IPOPT fails (``result.fit.success`` False, ``result.fit.message`` names the status),
    ``aerofoil.json`` is not written; ``summary.json`` and the figures are, for diagnosis.
    ``out_dir`` follows the output-folder contract (:func:`gkflight.cases.studies.run_folder.output_folder`).
    """
    options = {"glasgow_index": GLASGOW_INDEX, **(record_options or {})}
    records = tuple(read_record(f, **options) for f in record_files)
    validation = tuple(read_record(f, **options) for f in validation_files)
    aerofoil = AerofoilParameters.load_json(aerofoil_file) if aerofoil_file else None
    fit = identify_delays(records, validation=validation, aerofoil=aerofoil, target=target, joint=joint,
                          verbose=verbose, max_iter=max_iter, added_mass=added_mass, gk_drive=gk_drive)
    with output_folder(out_dir, COMMAND, overwrite=overwrite) as out:
        files = _write_outputs(out, fit, records, validation, record_files, validation_files, aerofoil_file, figures)
    return IdentifyTransientResult(fit, records, validation, moved(files, out, out_dir))


def _write_outputs(out, fit, records, validation, record_files, validation_files, aerofoil_file, figures) -> dict:
    """summary.json, aerofoil.json (converged fits only), loops.csv and the figures into ``out``."""
    summary = {"records": [str(f) for f in record_files], "validation": [str(f) for f in validation_files],
               "aerofoil": str(aerofoil_file) if aerofoil_file else None, **fit.summary(),
               "section_parameters": fit.parameters.to_dict()}
    summary["error_vs_k"] = [{"k": s.reduced_frequency, "role": s.role, "rms_gk": s.rms_gk,
                              "rms_quasistatic": s.rms_quasistatic} for s in fit.scores]
    files = {"summary": write_json(out / "summary.json", summary)}
    write_parameters_if_converged(fit, out, files)  # only a converged fit gives a parameter file
    rows = []
    for role, group in (("fit", records), ("validation", validation)):
        for record in group:
            p, gk = rollout_record(record, fit.model, fit.parameters, fit.record_cycles(record))
            qs = quasistatic_prediction(record, fit.quasistatic_model or fit.model)
            measured = measured_target(record, fit.model.target)
            for n in range(len(record)):
                rows.append(f"{record.name},{role},{record.time[n]:.6g},{record.alpha_deg[n]:.6g},"
                            f"{measured[n]:.6g},{gk[n]:.6g},{qs[n]:.6g},{p[n]:.6g}")
    files["arrays"] = out / "loops.csv"
    files["arrays"].write_text("record,role,time_s,alpha_deg,measured,gk,quasistatic,p\n" + "\n".join(rows) + "\n")
    if figures:
        use_headless_backend()
        files["loops_figure"] = save_figure(plot_loops(fit, records, validation), out / "loops.png")
        files["error_figure"] = save_figure(plot_error_vs_k(fit), out / "error_vs_k.png")
    return files


def add_arguments(parser) -> None:
    parser.add_argument("--records", nargs="+", default=[str(p) for p in DEFAULT_RECORDS], metavar="FILE",
                        help="time histories to fit: Glasgow run CSVs, or CSVs time_s|phase_rad, alpha_deg, cl[,cd] "
                             "or cn,ct[,cm] with a sidecar NAME.meta.json (semichord_m, airspeed_m_s, reynolds, "
                             "section, motion, source); default: the shipped deep-stall runs")
    parser.add_argument("--validate", nargs="*", default=[str(p) for p in DEFAULT_VALIDATION], metavar="FILE",
                        help="records only scored (default: the shipped light-stall and attached runs)")
    parser.add_argument("--aerofoil", default=None, metavar="JSON",
                        help="fixed quasistatic section (aerofoil.json); default: re-identify the "
                             "normal-force shape from the lowest-k record and refit it jointly")
    parser.add_argument("--target", choices=("normal", "lift"), default="normal",
                        help="coefficient compared with the data")
    parser.add_argument("--no-joint", action="store_true",
                        help="keep the re-identified section fixed (fit t1, t2 only)")
    parser.add_argument("--added-mass", action="store_true",
                        help="add Theodorsen's non-circulatory load of the records' motion (pitch about the quarter "
                             "chord) to the model; aerofoil.json then carries \"added_mass\": true")
    parser.add_argument("--gk-drive", choices=GK_DRIVES, default=None,
                        help="the lag's drive fitted with: taylor p0(alpha - tau2 alpha_dot), or p0 of a lagged "
                             "angle, lag ((0,1) Pade) or pade ((1,1) all-pass) (default: the --aerofoil file's, "
                             "taylor when re-identified); aerofoil.json carries it")
    parser.add_argument("--max-iter", type=count(1), default=200, help="IPOPT iteration limit of the delay fit")
    parser.add_argument("--semichord-m", type=positive("m"), default=None,
                        help="semichord b (m) of generic records (overrides their sidecar; Glasgow runs: run index)")
    parser.add_argument("--airspeed-m-s", type=positive("m/s"), default=None,
                        help="airspeed U (m/s) of generic records (overrides their sidecar)")
    parser.add_argument("--frequency-hz", type=positive("Hz"), default=None,
                        help="pitching frequency of generic records (overrides the sidecar's motion; needed for "
                             "phase_rad records without one)")
    parser.add_argument("--no-radians-check", action="store_true",
                        help="accept an alpha_deg column whose values all lie within +-3.2 (otherwise taken for radians)")


def run(args) -> int:
    for option in ("semichord_m", "airspeed_m_s", "frequency_hz"):
        value = getattr(args, option)
        if value is not None and not (np.isfinite(value) and value > 0):
            raise ValueError(f"--{option.replace('_', '-')} must be a positive number, got {value}")
    record_options = {"semichord": args.semichord_m, "airspeed": args.airspeed_m_s, "frequency_hz": args.frequency_hz,
                      "check_radians": not args.no_radians_check}
    try:
        result = identify_transient(args.records, args.out, validation_files=args.validate or (),
                                    aerofoil_file=args.aerofoil, target=args.target, joint=not args.no_joint,
                                    verbose=not args.quiet, max_iter=args.max_iter, record_options=record_options,
                                    added_mass=args.added_mass, gk_drive=args.gk_drive)
    except ArgumentError as error:  # the same message with the command line's flags
        raise ValueError(error.with_flags(FLAGS)) from None
    fit = result.fit
    if not fit.success:
        print(f"gkflight identify-transient: error: {fit.message} (no aerofoil.json written; see "
              f"{args.out_target}/summary.json)", file=sys.stderr)
        return 1
    if not args.quiet:
        print(f"identify-transient: {fit.message}; t1 = {fit.t1:.3f} [{fit.t1_interval[0]:.3f}, "
              f"{fit.t1_interval[1]:.3f}], t2 = {fit.t2:.3f} [{fit.t2_interval[0]:.3f}, {fit.t2_interval[1]:.3f}] (95%)")
        for s in fit.scores:
            k = "k unknown" if s.reduced_frequency is None else f"k {s.reduced_frequency:.3f}"
            print(f"  {s.name} ({s.role}, {k}): rms GK {s.rms_gk:.4f}, "
                  f"quasistatic {s.rms_quasistatic:.4f} ({100 * s.improvement:.0f}% lower)")
    return 0
