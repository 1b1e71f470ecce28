"""Results of a case: the force history of all restarts, the measured wall y+, steady
coefficients, the phase-averaged one-cycle record and the files it is written to
(``NAME.csv`` with the sidecar ``NAME.meta.json`` that
:func:`gkflight.identification.data.read_record` and ``gkflight identify-transient`` read)."""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gkflight.dynamics.pitching import PitchingMotion
from gkflight.identification.data import TimeHistory, read_openfoam_force_coefficients, write_record_metadata
from gkflight.identification.openfoam.case import CfdRun

__all__ = ["force_files", "read_force_history", "read_yplus_rows", "measured_yplus", "SteadyResult",
           "steady_coefficients", "SteadyGate", "GATE_TOLERANCE", "steady_gate", "window_means", "cycle_record", "cycle_changes", "write_record", "write_history_csv",
           "solver_cpu_time"]


def force_files(case_dir) -> list[Path]:
    """``forceCoeffs`` outputs of every (re)start, oldest first."""
    root = Path(case_dir) / "postProcessing" / "forceCoeffs"
    files = [f for f in root.glob("*/*.dat") if f.name.startswith(("coefficient", "forceCoeffs"))]
    return sorted(files, key=lambda f: (float(f.parent.name), f.stat().st_mtime))


def read_force_history(case_dir, run: CfdRun) -> TimeHistory:
    """The forces of all restarts as one history; rows of a restart replace the later rows of
    the previous segment.  alpha(t) from the run's motion (or its steady angle)."""
    files = force_files(case_dir)
    if not files:
        raise FileNotFoundError(f"{case_dir}: no forceCoeffs output under postProcessing/forceCoeffs")

    def alpha_deg(t):
        if run.steady:
            return np.full_like(t, run.alpha_deg)
        return np.degrees(run.motion.alpha(t))

    pieces = []
    for path in files:
        record = read_openfoam_force_coefficients(path, alpha_deg=alpha_deg, semichord=run.semichord,
                                                  airspeed=run.airspeed, check_radians=False)
        pieces = [piece[piece["time"] < record.time[0]] for piece in pieces]
        pieces.append(_Rows(time=record.time, cl=record.cl, cd=record.cd, cm=record.cm))
    merged = {key: np.concatenate([piece[key] for piece in pieces]) for key in ("time", "cl", "cd", "cm")}
    frequency = None if run.steady else run.motion.angular_frequency / (2 * math.pi)
    return TimeHistory(time=merged["time"], alpha=np.radians(alpha_deg(merged["time"])), cl=merged["cl"],
                       cd=merged["cd"], cm=merged["cm"], frequency_hz=frequency,
                       reduced_frequency=None if run.steady else run.motion.reduced_frequency,
                       semichord=run.semichord, airspeed=run.airspeed, reynolds=run.reynolds,
                       source=str(Path(case_dir)), description=run.name)


class _Rows(dict):
    """Columns of one force file, sliceable by a boolean mask."""

    def __getitem__(self, key):
        if isinstance(key, np.ndarray):
            return _Rows({k: v[key] for k, v in self.items()})
        return dict.__getitem__(self, key)


def read_yplus_rows(case_dir) -> np.ndarray:
    """Rows (time, min, max, mean) of wall y+ on the aerofoil at every ``yPlus`` output of every
    (re)start, by time (a restart's rows replace the later rows of the previous segment)."""
    files = sorted((Path(case_dir) / "postProcessing" / "yPlus").glob("*/yPlus*.dat"),
                   key=lambda f: (float(f.parent.name), f.stat().st_mtime))
    rows = []
    for path in files:
        segment = [line.split() for line in path.read_text(errors="replace").splitlines()
                   if line.strip() and not line.startswith("#")]
        segment = [[float(v) for v in (r[0], *r[2:5])] for r in segment if len(r) >= 5 and r[1] == "aerofoil"]
        if segment:
            rows = [r for r in rows if r[0] < segment[0][0]] + segment
    return np.array(rows, dtype=float).reshape(-1, 4)


def solver_cpu_time(case_dir, application: str) -> float:
    """CPU seconds of the solver over all its (re)starts: the sum of the last ``ExecutionTime``
    of each segment of ``log.<application>`` (segments begin with the ``// gkflight:`` line)."""
    path = Path(case_dir) / f"log.{application}"
    if not path.exists():
        return 0.0
    total = 0.0
    for segment in path.read_text(errors="replace").split("// gkflight:"):
        times = re.findall(r"^ExecutionTime = ([0-9.eE+-]+) s", segment, re.MULTILINE)
        total += float(times[-1]) if times else 0.0
    return total


def measured_yplus(case_dir, run: CfdRun) -> dict | None:
    """Measured wall y+ of a case: the surface mean, min and max of the last output (a steady
    run) or averaged over the outputs after the first cycle (a pitching run: every quarter
    cycle); ``mean`` is the statistic the calibrated estimate predicts.  None without output."""
    rows = read_yplus_rows(case_dir)
    if not len(rows):
        return None
    chosen = rows[-1:] if run.steady else rows[rows[:, 0] > run.motion.period * (1 + 1e-6)]
    if not len(chosen):
        chosen = rows[-1:]
    return {"time": float(chosen[-1, 0]), "writes": int(len(chosen)), "min": float(chosen[:, 1].min()),
            "max": float(chosen[:, 2].max()), "mean": float(chosen[:, 3].mean()),
            "estimate": run.yplus_estimate}


# ----------------------------------------------------------------------------------------
# post-processing: steady coefficients, one-cycle records, sidecar metadata
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SteadyResult:
    """Coefficients of a steady run averaged over the last ``fraction`` of its iterations;
    ``cl_std`` measures how far the iterations are from a steady state (post-stall
    solutions oscillate)."""

    alpha_deg: float
    cl: float
    cd: float
    cm: float
    cl_std: float
    iterations: int


def steady_coefficients(history: TimeHistory, fraction: float = 0.25) -> SteadyResult:
    n = len(history)
    tail = slice(n - max(int(round(fraction * n)), 1), n)
    cm = history.cm if history.cm is not None else np.full(n, np.nan)
    return SteadyResult(float(np.degrees(history.alpha[0])), float(np.mean(history.cl[tail])),
                        float(np.mean(history.cd[tail])), float(np.mean(cm[tail])), float(np.std(history.cl[tail])),
                        n)


@dataclass(frozen=True)
class SteadyGate:
    """Convergence gate of a steady angle run as URANS: the mean of c_l over the last window of
    ``window_convective`` convective times c / U against the mean over the window before it.
    ``settled`` when they differ by less than ``tolerance`` of the last mean; an unsettled
    point keeps its mean, amplitude (half peak-to-peak of c_l in the last window) and dominant
    frequency, and must not enter a fitted polar."""

    settled: bool
    cl: float  # means over the last window
    cd: float
    cm: float
    cl_previous: float  # mean c_l over the window before
    relative_change: float
    cl_amplitude: float
    strouhal: float  # dominant f c / U of c_l in the last window (linear drift removed); nan if flat
    window_convective: float
    tolerance: float
    end_convective: float


def _window_mean(t: np.ndarray, y: np.ndarray, start: float, end: float) -> float:
    chosen = (t >= start) & (t <= end)
    return float(np.trapezoid(y[chosen], t[chosen]) / (t[chosen][-1] - t[chosen][0]))


def window_means(history: TimeHistory, window_convective: float = 5.0) -> list[dict]:
    """The time means of c_l and c_d (and the standard deviation of c_l) over consecutive windows of
    ``window_convective`` c/U counted back from the end, as the gate's, oldest first (a window
    starting within the run's first window, the start-up from uniform flow, is left out):
    ``{"from_convective", "cl", "cl_std", "cd"}``."""
    t = np.asarray(history.time, dtype=float) * history.airspeed / (2 * history.semichord)
    cl, cd = np.asarray(history.cl, dtype=float), np.asarray(history.cd, dtype=float)
    out, end = [], float(t[-1])
    while end - window_convective > t[0] + window_convective - 1e-9:
        start = end - window_convective
        mean = _window_mean(t, cl, start, end)
        out.append({"from_convective": start, "cl": mean, "cd": _window_mean(t, cd, start, end),
                    "cl_std": float(np.sqrt(_window_mean(t, (cl - mean) ** 2, start, end)))})
        end = start
    return out[::-1]


#: the steady gate's relative tolerance on the change of the window mean of c_l
GATE_TOLERANCE = 0.01


def steady_gate(history: TimeHistory, window_convective: float = 5.0, tolerance: float = GATE_TOLERANCE,
                samples: int = 512) -> SteadyGate:
    """Gate of a steady URANS history (time in s; c / U = 2 semichord / airspeed):
    |mean_last - mean_previous| < tolerance |mean_last| over two windows of ``window_convective``."""
    if not (math.isfinite(window_convective) and window_convective >= 1.0):
        raise ValueError(f"window_convective must be >= 1 convective time (c / U), got {window_convective!r}")
    if not 0 < tolerance < 1:
        raise ValueError(f"tolerance must be in (0, 1), got {tolerance!r}")
    t = np.asarray(history.time, dtype=float) * history.airspeed / (2 * history.semichord)
    end = float(t[-1])
    if end - t[0] < 2 * window_convective:
        raise ValueError(f"{history.source or history.description}: the run covers {end - t[0]:.3g} c/U; the gate "
                         f"needs two windows of {window_convective:g} c/U")
    start = end - window_convective
    cm = history.cm if history.cm is not None else np.full(len(t), np.nan)
    means = [_window_mean(t, np.asarray(y, dtype=float), start, end) for y in (history.cl, history.cd, cm)]
    previous = _window_mean(t, np.asarray(history.cl, dtype=float), start - window_convective, start)
    change = abs(means[0] - previous) / max(abs(means[0]), 1e-12)
    grid = np.linspace(start, end, samples)
    values = np.interp(grid, t, history.cl)
    residual = values - np.polyval(np.polyfit(grid, values, 1), grid)
    spectrum = np.abs(np.fft.rfft(residual))[1:]
    frequencies = np.fft.rfftfreq(samples, grid[1] - grid[0])[1:]
    strouhal = float(frequencies[np.argmax(spectrum)]) if spectrum.max() > 1e-9 * samples else float("nan")
    return SteadyGate(bool(change < tolerance), *means, previous, float(change), 0.5 * float(np.ptp(values)), strouhal,
                      float(window_convective), float(tolerance), end)


def cycle_record(history: TimeHistory, motion: PitchingMotion, discard_cycles: int = 1,
                 samples: int = 128, average_last: int | None = None) -> tuple[TimeHistory, float]:
    """Phase average of the complete cycles after the first ``discard_cycles`` (start-up from
    uniform flow; with ``average_last``, only the last that many of them), sampled at
    t_n = n / (N f), n < N: a periodic one-cycle record.

    Returns the record and the cycle-to-cycle spread: max |c_l| difference between the last
    two averaged cycles (0 if only one cycle is averaged)."""
    period = motion.period
    # a run may end half a time step short of its last period; the last phase sample lies
    # T/128 before the period's end, so 0.5% of a period is tolerated without extrapolation
    complete = int(math.floor(history.time[-1] / period + 0.005))
    cycles = list(range(discard_cycles, complete))[-average_last if average_last else None:]
    if not cycles:
        raise ValueError(f"{history.source}: {history.time[-1] / period:.3g} cycles simulated; need more than "
                         f"{discard_cycles} complete cycle(s) (the first is start-up)")
    phase_time = np.arange(samples) * period / samples
    columns = {}
    spread = 0.0
    for name in ("cl", "cd", "cm"):
        values = getattr(history, name)
        per_cycle = np.array([np.interp(j * period + phase_time, history.time, values) for j in cycles])
        columns[name] = per_cycle.mean(axis=0)
        if name == "cl" and len(cycles) >= 2:
            spread = float(np.max(np.abs(per_cycle[-1] - per_cycle[-2])))
    record = TimeHistory(time=phase_time, alpha=motion.alpha(phase_time), cl=columns["cl"], cd=columns["cd"],
                         cm=columns["cm"], frequency_hz=1.0 / period, reduced_frequency=motion.reduced_frequency,
                         semichord=motion.semichord, airspeed=motion.airspeed, reynolds=history.reynolds,
                         periodic=True, source=history.source,
                         description=f"CFD {history.description}: cycles {cycles[0] + 1}..{cycles[-1] + 1} of "
                                     f"{complete}, phase-averaged")
    return record, spread


def cycle_changes(history: TimeHistory, motion: PitchingMotion, samples: int = 128) -> list[dict]:
    """Cycle-to-cycle change of c_l: for each complete cycle j >= 2 (1-based), the max and rms
    of c_l(cycle j) - c_l(cycle j - 1) at ``samples`` uniform phases.  Periodicity shows as
    changes that fall towards zero."""
    period = motion.period
    complete = int(math.floor(history.time[-1] / period + 0.005))
    phase_time = np.arange(samples) * period / samples
    cycles = [np.interp(j * period + phase_time, history.time, history.cl) for j in range(complete)]
    return [{"cycle": j + 1, "max_abs_cl_change": float(np.max(np.abs(cycles[j] - cycles[j - 1]))),
             "rms_cl_change": float(np.sqrt(np.mean((cycles[j] - cycles[j - 1]) ** 2))),
             "cl_max": float(cycles[j].max())} for j in range(1, complete)]


def write_record(record: TimeHistory, path, *, section: str, motion: PitchingMotion, source: str) -> Path:
    """``path`` (CSV ``phase_rad,alpha_deg,cl,cd,cm``, one periodic cycle) and its sidecar
    ``*.meta.json`` (:func:`gkflight.identification.data.write_record_metadata`), so that
    :func:`gkflight.identification.data.read_record` and ``gkflight identify-transient`` read it."""
    path = Path(path)
    phase = 2 * math.pi * record.time * record.frequency_hz
    rows = [f"{ph:.15g},{a:.12g},{cl:.8g},{cd:.8g},{cm:.8g}"
            for ph, a, cl, cd, cm in zip(phase, record.alpha_deg, record.cl, record.cd, record.cm)]
    path.write_text("phase_rad,alpha_deg,cl,cd,cm\n" + "\n".join(rows) + "\n")
    write_record_metadata(path, semichord_m=motion.semichord, airspeed_m_s=motion.airspeed, reynolds=record.reynolds,
                          section=section, motion=motion, source=source)
    return path


def write_history_csv(history: TimeHistory, path) -> Path:
    """The raw force history (every time step): ``time_s,alpha_deg,cl,cd,cm``."""
    path = Path(path)
    cm = history.cm if history.cm is not None else np.full(len(history), np.nan)
    rows = [f"{t:.10g},{a:.8g},{cl:.8g},{cd:.8g},{m:.8g}"
            for t, a, cl, cd, m in zip(history.time, history.alpha_deg, history.cl, history.cd, cm)]
    path.write_text("time_s,alpha_deg,cl,cd,cm\n" + "\n".join(rows) + "\n")
    return path
