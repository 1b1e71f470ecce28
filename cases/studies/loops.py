"""Study ``gkflight loops``: GK dynamic-stall loops of a pitching aerofoil at reduced frequency k.

Reproduces the kind of figures of Pons and Cirak Figs 3.2, 3.3 and 3.5-3.8: one panel per k
with the GK loop and the quasistatic curve, the p0 sigmoid, and the attached/separated
components with their quasistatic mix.  With added mass (``added_mass``; default: the aerofoil
file's) Theodorsen's non-circulatory c_l and c_m of the pitching motion (about the quarter chord,
:func:`gkflight.dynamics.added_mass.pitching_coefficients`) are added to the GK loop.  ``gk_drive``
(default: the aerofoil file's) chooses the lag's drive, "taylor" p0(alpha - tau2 alpha_dot) or "lag"
p0(alpha_d) with the lagged angle (docs/model.md, "The drive of the lag").
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from gkflight.dynamics.added_mass import pitching_coefficients
from gkflight.dynamics.aerofoil import (COEFFICIENT_NAMES, GK_DRIVES, AerofoilParameters, attached, p0,
                               quasistatic_coefficients, separated)
from gkflight.dynamics.pitching import PitchingHistory, PitchingMotion, cycles_to_periodic, loop_area, simulate_pitching
from gkflight.dynamics.validity import VALIDITY_LIMIT_K  # k <= 0.70, Pons and Cirak Sec. 3.2.5

from ..paths import load_aerofoil
from .arguments import Range, count, positive
from .run_folder import output_folder, save_figure, use_headless_backend, write_json

__all__ = ["COMMAND", "HELP", "SEED_REDUCED_FREQUENCIES", "REDUCED_FREQUENCY", "ALPHA_MEAN_DEG",
           "ALPHA_AMPLITUDE_DEG", "CHORD", "AIRSPEED", "CYCLES", "STEPS_PER_CYCLE", "LoopSummary", "LoopsResult",
           "with_added_mass", "run_loops", "plot_loops", "plot_p0", "plot_components", "add_arguments", "write_loops", "print_loops",
           "run"]

COMMAND = "loops"
HELP = "GK dynamic-stall loops of a pitching aerofoil at k = 0.175, 0.35, 0.70, 1.40"

SEED_REDUCED_FREQUENCIES = (0.175, 0.35, 0.70, 1.40)

REDUCED_FREQUENCY = positive()
ALPHA_MEAN_DEG = Range(-180.0, 180.0, unit="deg")
ALPHA_AMPLITUDE_DEG = Range(0.0, 180.0, unit="deg")
CHORD = positive("m")
AIRSPEED = positive("m/s")
CYCLES = count(1)
STEPS_PER_CYCLE = count(8)


@dataclass(frozen=True)
class LoopSummary:
    reduced_frequency: float
    cl_max: float
    cl_max_quasistatic: float
    stall_angle_deg: float
    stall_angle_quasistatic_deg: float
    loop_area_cl_alpha: float  # in the (alpha [rad], cl) plane, positive clockwise
    periodicity_error: float  # max |p(t + T) - p(t)| over the last cycle
    cycles: int  # cycles simulated (at least the requested ones, more until periodic)

    @property
    def stall_delay_deg(self) -> float:
        return self.stall_angle_deg - self.stall_angle_quasistatic_deg


@dataclass(frozen=True)
class LoopsResult:
    parameters: AerofoilParameters
    motions: tuple[PitchingMotion, ...]
    histories: tuple[PitchingHistory, ...]
    summaries: tuple[LoopSummary, ...]
    wall_time_s: float = field(default=0.0)
    added_mass: bool = False


def with_added_mass(history: PitchingHistory, motion: PitchingMotion) -> PitchingHistory:
    """``history`` with Theodorsen's non-circulatory c_l, c_m of the sinusoid added
    (alpha_ddot = -omega^2 (alpha - alpha_mean) exactly)."""
    alpha_ddot = -motion.angular_frequency ** 2 * (history.alpha - math.radians(motion.alpha_mean_deg))
    cl, cm = pitching_coefficients(history.alpha, history.alpha_rate, alpha_ddot, motion.airspeed, motion.semichord)
    return dataclasses.replace(history, cl=history.cl + cl, cm=history.cm + cm)


def run_loops(parameters: AerofoilParameters, reduced_frequencies=SEED_REDUCED_FREQUENCIES,
              alpha_mean_deg: float = 15.0, alpha_amplitude_deg: float = 10.0, chord: float = 0.25,
              airspeed: float = 15.0, cycles: int = 6, steps_per_cycle: int = 2000,
              periodic_tolerance: float = 1e-9, added_mass: bool | None = None,
              gk_drive: str | None = None) -> LoopsResult:
    """Simulate one periodic loop per reduced frequency and summarise it.

    ``added_mass`` (None: ``parameters.added_mass``) adds the non-circulatory loads
    (:func:`with_added_mass`); ``gk_drive`` (None: ``parameters.gk_drive``) sets the lag's drive
    (the result's ``parameters`` carry it).

    Each k runs at least ``cycles`` periods and as many more as the start-up transient needs
    to decay below ``periodic_tolerance`` in p (:func:`gkflight.dynamics.pitching.cycles_to_periodic`;
    large delays at high k need tens of cycles).  Per k: cl_max, the loop area in the
    (alpha, cl) plane and the stall angle (cl maximum) against the quasistatic curve.
    """
    for k in reduced_frequencies:
        REDUCED_FREQUENCY.check("reduced frequency k", k)
    ALPHA_MEAN_DEG.check("alpha_mean_deg", alpha_mean_deg)
    ALPHA_AMPLITUDE_DEG.check("alpha_amplitude_deg", alpha_amplitude_deg)
    CHORD.check("chord", chord)
    AIRSPEED.check("airspeed", airspeed)
    CYCLES.check("cycles", cycles)
    STEPS_PER_CYCLE.check("steps_per_cycle", steps_per_cycle)
    added_mass = parameters.added_mass if added_mass is None else added_mass
    if not isinstance(added_mass, bool):
        raise ValueError(f"added_mass must be True, False or None, got {added_mass!r}")
    if gk_drive is not None:
        if gk_drive not in GK_DRIVES:
            raise ValueError(f"gk_drive must be one of {', '.join(map(repr, GK_DRIVES))} or None, got {gk_drive!r}")
        parameters = parameters.replace(gk_drive=gk_drive)
    start = time.perf_counter()
    motions, histories, summaries = [], [], []
    # quasistatic reference over the motion's range, finely sampled
    grid = np.radians(np.linspace(alpha_mean_deg - alpha_amplitude_deg, alpha_mean_deg + alpha_amplitude_deg, 4001))
    cl_quasistatic = quasistatic_coefficients(grid, parameters)[0]
    for k in reduced_frequencies:
        motion = PitchingMotion(alpha_mean_deg, alpha_amplitude_deg, float(k), chord=chord, airspeed=airspeed)
        cycles_k = max(cycles, cycles_to_periodic(parameters, motion, periodic_tolerance))
        history = simulate_pitching(parameters, motion, cycles=cycles_k, steps_per_cycle=steps_per_cycle)
        if added_mass:
            history = with_added_mass(history, motion)
        motions.append(motion)
        histories.append(history)
        summaries.append(LoopSummary(
            reduced_frequency=float(k),
            cl_max=float(history.cl.max()),
            cl_max_quasistatic=float(cl_quasistatic.max()),
            stall_angle_deg=float(history.alpha_deg[np.argmax(history.cl)]),
            stall_angle_quasistatic_deg=float(np.degrees(grid[np.argmax(cl_quasistatic)])),
            loop_area_cl_alpha=loop_area(history.alpha, history.cl),
            periodicity_error=history.periodicity_error,
            cycles=cycles_k,
        ))
    return LoopsResult(parameters, tuple(motions), tuple(histories), tuple(summaries),
                       time.perf_counter() - start, added_mass)


# ----------------------------------------------------------------------------------------
# figures
# ----------------------------------------------------------------------------------------
def plot_loops(result: LoopsResult):
    import matplotlib.pyplot as plt

    labels = {"lift": "$c_l$", "drag": "$c_d$", "moment": "$c_m$"}
    count = len(result.histories)
    figure, axes = plt.subplots(3, count, figsize=(3.6 * count, 8.5), squeeze=False, sharex="col")
    for column, (motion, history, summary) in enumerate(zip(result.motions, result.histories, result.summaries)):
        low = motion.alpha_mean_deg - motion.alpha_amplitude_deg
        high = motion.alpha_mean_deg + motion.alpha_amplitude_deg
        grid = np.linspace(low, high, 400)
        quasistatic = quasistatic_coefficients(np.radians(grid), result.parameters)
        dynamic = (history.cl, history.cd, history.cm)
        for row, name in enumerate(COEFFICIENT_NAMES):
            axis = axes[row, column]
            axis.plot(grid, quasistatic[row], "k--", lw=1.2, label="quasistatic")
            axis.plot(history.alpha_deg, dynamic[row], "C3", lw=1.5,
                      label="GK + added mass" if result.added_mass else "GK")
            axis.grid(alpha=0.3)
            if column == 0:
                axis.set_ylabel(labels[name])
            if row == 2:
                axis.set_xlabel(r"$\alpha$ [deg]")
        flag = "" if summary.reduced_frequency <= VALIDITY_LIMIT_K else " (beyond validity)"
        axes[0, column].set_title(f"k = {summary.reduced_frequency:g}{flag}")
    axes[0, 0].legend(loc="lower right", fontsize=8)
    figure.suptitle(f"GK dynamic-stall loops, alpha = {result.motions[0].alpha_mean_deg:g} "
                    f"+- {result.motions[0].alpha_amplitude_deg:g} deg ({result.parameters.name})")
    figure.tight_layout()
    return figure


def plot_p0(parameters: AerofoilParameters):
    import matplotlib.pyplot as plt

    alpha_deg = np.linspace(0, 90, 901)
    figure, axis = plt.subplots(figsize=(6, 4))
    axis.plot(alpha_deg, p0(np.radians(alpha_deg), parameters), label=f"leading edge ($w_+$ = {parameters.w_plus:g})")
    axis.plot(alpha_deg, p0(np.radians(180 - alpha_deg), parameters), "--",
              label=f"trailing edge ($w_-$ = {parameters.w_minus:g}), 180 deg - |alpha|")
    axis.axhline(0.5, color="0.6", lw=0.8)
    axis.set_xlabel(r"angle from the attached direction [deg]")
    axis.set_ylabel(r"$p_0$ (1 attached, 0 separated)")
    axis.grid(alpha=0.3)
    axis.legend()
    axis.set_title("quasistatic mixing function $p_0$")
    return figure


def plot_components(parameters: AerofoilParameters):
    import matplotlib.pyplot as plt

    alpha_deg = np.linspace(-180, 180, 1441)
    alpha = np.radians(alpha_deg)
    mixed = quasistatic_coefficients(alpha, parameters)
    figure, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    for row, name in enumerate(COEFFICIENT_NAMES):
        shape = parameters.shape(name)
        axes[row].plot(alpha_deg, attached(alpha, shape, parameters), "C0", lw=1, label="attached")
        axes[row].plot(alpha_deg, separated(alpha, shape, parameters), "C1", lw=1, label="separated")
        axes[row].plot(alpha_deg, mixed[row], "k", lw=1.6, label="quasistatic mix, p = p0")
        axes[row].set_ylabel({"lift": "$c_l$", "drag": "$c_d$", "moment": "$c_m$"}[name])
        span = np.ptp(mixed[row])
        axes[row].set_ylim(mixed[row].min() - 0.3 * span - 0.05, mixed[row].max() + 0.3 * span + 0.05)
        axes[row].grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel(r"$\alpha$ [deg]")
    axes[-1].set_xticks(np.arange(-180, 181, 45))
    figure.suptitle(f"attached and separated models ({parameters.name})")
    figure.tight_layout()
    return figure


# ----------------------------------------------------------------------------------------
# CLI
# ----------------------------------------------------------------------------------------
def add_arguments(parser) -> None:
    parser.add_argument("--aerofoil", help="aerofoil parameter JSON (default: shipped NACA 0012)")
    parser.add_argument("--k", type=REDUCED_FREQUENCY, nargs="+", default=list(SEED_REDUCED_FREQUENCIES),
                        help="reduced frequencies k = b omega / U (> 0)")
    parser.add_argument("--alpha-mean-deg", type=ALPHA_MEAN_DEG, default=15.0, help="mean angle (deg, -180..180)")
    parser.add_argument("--alpha-amplitude-deg", type=ALPHA_AMPLITUDE_DEG, default=10.0,
                        help="pitching amplitude (deg, 0..180)")
    parser.add_argument("--chord", type=CHORD, default=0.25, help="chord [m] (> 0)")
    parser.add_argument("--airspeed", type=AIRSPEED, default=15.0, help="airspeed U [m/s] (> 0)")
    parser.add_argument("--cycles", type=CYCLES, default=6,
                        help="minimum number of cycles per k (more are run until p is periodic to 1e-9)")
    parser.add_argument("--steps-per-cycle", type=STEPS_PER_CYCLE, default=2000, help="time steps per cycle (>= 8)")
    parser.add_argument("--added-mass", action=argparse.BooleanOptionalAction, default=None,
                        help="add Theodorsen's non-circulatory c_l, c_m of the pitching motion (about the quarter "
                             "chord) to the GK loops (default: the aerofoil file's \"added_mass\")")
    parser.add_argument("--gk-drive", choices=GK_DRIVES, default=None,
                        help="the lag's drive: taylor, p0(alpha - tau2 alpha_dot), or lag, p0 of the lagged angle "
                             "tau2 d(alpha_d)/dt = alpha - alpha_d (default: the aerofoil file's \"gk_drive\")")


def write_loops(result: LoopsResult, out_dir, overwrite: bool = False) -> dict:
    """Write summary.json, loops.png, p0.png, components.png and loops.npz; returns the summary.

    ``out_dir`` follows the output-folder contract (:func:`.run_folder.output_folder`)."""
    with output_folder(out_dir, COMMAND, overwrite=overwrite) as out:
        return _write_loops(result, out)


def _write_loops(result: LoopsResult, out) -> dict:
    use_headless_backend()
    parameters = result.parameters
    save_figure(plot_loops(result), out / "loops.png")
    save_figure(plot_p0(parameters), out / "p0.png")
    save_figure(plot_components(parameters), out / "components.png")
    arrays = {}
    for summary, history in zip(result.summaries, result.histories):
        tag = f"k{summary.reduced_frequency:g}".replace(".", "p")
        for name in ("time", "alpha", "alpha_rate", "p", "cl", "cd", "cm"):
            arrays[f"{tag}_{name}"] = getattr(history, name)
    np.savez(out / "loops.npz", **arrays)
    motion = result.motions[0]
    summary = {
        "study": "loops",
        "aerofoil": parameters.name,
        "alpha_mean_deg": motion.alpha_mean_deg,
        "alpha_amplitude_deg": motion.alpha_amplitude_deg,
        "chord_m": motion.chord,
        "airspeed_m_s": motion.airspeed,
        "t1": parameters.t1,
        "t2": parameters.t2,
        "added_mass": result.added_mass,
        "gk_drive": parameters.gk_drive,
        "validity_limit_k": VALIDITY_LIMIT_K,
        "loops": [{
            "k": s.reduced_frequency,
            "cl_max": s.cl_max,
            "cl_max_quasistatic": s.cl_max_quasistatic,
            "loop_area_cl_alpha_rad": s.loop_area_cl_alpha,
            "stall_angle_deg": s.stall_angle_deg,
            "stall_angle_quasistatic_deg": s.stall_angle_quasistatic_deg,
            "stall_delay_deg": s.stall_delay_deg,
            "periodicity_error_p": s.periodicity_error,
            "cycles": s.cycles,
            "within_validity": s.reduced_frequency <= VALIDITY_LIMIT_K,
        } for s in result.summaries],
        "wall_time_s": result.wall_time_s,
    }
    write_json(out / "summary.json", summary)
    return summary


def print_loops(result: LoopsResult, out_dir) -> None:
    motion = result.motions[0]
    print(f"gkflight loops: {result.parameters.name}, alpha = {motion.alpha_mean_deg:g} +- "
          f"{motion.alpha_amplitude_deg:g} deg{', with added mass' if result.added_mass else ''}"
          f"{', lag drive' if result.parameters.gk_drive == 'lag' else ''}")
    print("      k   cl_max  (quasi)  stall delay [deg]  loop area")
    for s in result.summaries:
        print(f"  {s.reduced_frequency:5.3f}  {s.cl_max:7.3f}  {s.cl_max_quasistatic:7.3f}"
              f"  {s.stall_delay_deg:17.2f}  {s.loop_area_cl_alpha:9.4f}")
    print(f"  wrote {out_dir}: summary.json, loops.png, p0.png, components.png, loops.npz")


def run(args) -> int:
    parameters = load_aerofoil(args.aerofoil)
    result = run_loops(parameters, args.k, args.alpha_mean_deg, args.alpha_amplitude_deg, args.chord,
                       args.airspeed, args.cycles, args.steps_per_cycle, added_mass=args.added_mass,
                       gk_drive=args.gk_drive)
    write_loops(result, args.out)
    if not args.quiet:
        print_loops(result, args.out_target)
    return 0
