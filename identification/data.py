"""Readers for aerofoil data: quasistatic polars and transient force histories.

Two containers, both frozen dataclasses with angles in radians:

* :class:`Polar` -- a quasistatic polar alpha -> (cl, cd[, cm]);
* :class:`TimeHistory` -- alpha(t) and force coefficients of one run (pitching aerofoil, CFD).

Readers: :func:`read_polar_csv` (``alpha_deg,cl,cd[,cm]``), :func:`read_aerodyn_polar`
(AeroDyn v13/v15 tables), :func:`read_xfoil_polar` (XFOIL and UIUC polar text),
:func:`read_polar` (by extension/content), :func:`read_time_history_csv` (time or cycle phase
plus frequency; cl/cd or cn/ct), :func:`read_openfoam_force_coefficients` (``forceCoeffs``
``coefficient.dat``) and :func:`read_glasgow_run` (a Glasgow dynamic-stall run, metadata
looked up in the shipped run index).

Normal/chord force to lift/drag, ct positive towards the leading edge:
    cl = cn cos(alpha) + ct sin(alpha),   cd = cn sin(alpha) - ct cos(alpha).

Every reader raises :class:`DataFormatError` (a ValueError) naming the file, line and column.
"""
from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

GLASGOW_INDEX_NAME = "glasgow_runs_index.csv"  # the run index, looked for beside a run file
GLASGOW_CHORD = 0.55  # m (cases/data/PROVENANCE.md section 3)
RADIAN_LIKE_LIMIT_DEG = 3.2  # |alpha| never above this in a "degree" column: looks like radians


class DataFormatError(ValueError):
    """Bad input file: the message names the file, line and column."""


# ----------------------------------------------------------------------------------------
# containers
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Polar:
    """Quasistatic polar. ``alpha`` in rad (sorted ascending); ``cm`` may be None."""

    alpha: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    cm: np.ndarray | None = None
    source: str = ""
    reynolds: float | None = None
    mirrored: bool = False
    description: str = ""

    @property
    def alpha_deg(self) -> np.ndarray:
        return np.degrees(self.alpha)

    def coefficients(self) -> dict[str, np.ndarray]:
        """{'lift': cl, 'drag': cd[, 'moment': cm]} for the coefficients present."""
        data = {"lift": self.cl, "drag": self.cd}
        if self.cm is not None:
            data["moment"] = self.cm
        return data

    def __len__(self) -> int:
        return len(self.alpha)


@dataclass(frozen=True)
class TimeHistory:
    """One force history: time (s), alpha (rad) and coefficients (None where absent).

    ``semichord`` b (m), ``airspeed`` U (m/s), ``frequency_hz`` f of a periodic motion,
    ``reduced_frequency`` k = 2 pi f b / U.  ``periodic`` means the samples cover exactly one
    cycle (sample n at t_n = n / (N f)).
    """

    time: np.ndarray
    alpha: np.ndarray
    cl: np.ndarray
    cd: np.ndarray | None
    cm: np.ndarray | None = None
    cn: np.ndarray | None = None
    ct: np.ndarray | None = None
    frequency_hz: float | None = None
    reduced_frequency: float | None = None
    semichord: float = 0.5
    airspeed: float = 1.0
    reynolds: float | None = None
    mach: float | None = None
    periodic: bool = False
    source: str = ""
    description: str = ""

    @property
    def alpha_deg(self) -> np.ndarray:
        return np.degrees(self.alpha)

    @property
    def name(self) -> str:
        return Path(self.source).stem if self.source else "record"

    def normal_force(self) -> np.ndarray:
        """cn, measured or from cl, cd: cn = cl cos(alpha) + cd sin(alpha)."""
        if self.cn is not None:
            return self.cn
        if self.cd is None:
            raise ValueError(f"{self.source}: normal force needs cn or both cl and cd")
        return self.cl * np.cos(self.alpha) + self.cd * np.sin(self.alpha)

    def __len__(self) -> int:
        return len(self.time)


def normal_chord_to_lift_drag(alpha, cn, ct):
    """(cl, cd) from normal and chord force, ct positive towards the leading edge."""
    alpha, cn, ct = (np.asarray(v, dtype=float) for v in (alpha, cn, ct))
    return cn * np.cos(alpha) + ct * np.sin(alpha), cn * np.sin(alpha) - ct * np.cos(alpha)


def reduced_frequency(frequency_hz: float, semichord: float, airspeed: float) -> float:
    """k = omega b / U."""
    return 2.0 * math.pi * frequency_hz * semichord / airspeed


# ----------------------------------------------------------------------------------------
# table parsing with line numbers
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Table:
    path: str
    columns: dict[str, np.ndarray]
    lines: dict[str, np.ndarray] = field(default_factory=dict)  # file line number of each row

    def line_of(self, row: int) -> int:
        return int(next(iter(self.lines.values()))[row]) if self.lines else row + 2


def _read_text(path) -> tuple[str, list[str]]:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    text = path.read_text(encoding="utf-8-sig", errors="replace")  # a UTF-8 byte-order mark is dropped
    if not text.strip():
        raise DataFormatError(f"{path}: empty file (no header, no data rows)")
    return str(path), text.splitlines()


def _parse_number(text: str, path: str, line: int, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise DataFormatError(f"{path}: line {line}, column '{column}': not a number: {text!r}") from None
    if not math.isfinite(value):
        raise DataFormatError(f"{path}: line {line}, column '{column}': value is {text!r} (not finite)")
    return value


def _rows_to_table(path: str, header: list[str], rows: list[tuple[int, list[str]]],
                   required: tuple[str, ...], header_line: int) -> _Table:
    """Numeric columns of ``rows`` (each (line number, fields)); checks required names."""
    names = [h.strip() for h in header]
    missing = [name for name in required if name not in names]
    if missing:
        raise DataFormatError(
            f"{path}: line {header_line} (header): missing column(s) {', '.join(repr(m) for m in missing)}; "
            f"found {names}")
    if not rows:
        raise DataFormatError(f"{path}: no data rows after the header on line {header_line}")
    values = {name: [] for name in names}
    for line, fields in rows:
        if len(fields) < len(names):
            missing_col = names[len(fields)]
            raise DataFormatError(f"{path}: line {line}, column '{missing_col}': missing value "
                                  f"({len(fields)} fields, expected {len(names)})")
        for name, text in zip(names, fields):
            values[name].append(_parse_number(text.strip(), path, line, name))
    line_numbers = np.array([line for line, _ in rows])
    return _Table(path, {k: np.array(v) for k, v in values.items()}, {"line": line_numbers})


def _read_csv_table(path, required: tuple[str, ...]) -> _Table:
    path, lines = _read_text(path)
    records = [(i + 1, row) for i, row in enumerate(csv.reader(lines))
               if row and not row[0].lstrip().startswith("#") and any(c.strip() for c in row)]
    if not records:
        raise DataFormatError(f"{path}: empty file (no header, no data rows)")
    header_line, header = records[0]
    return _rows_to_table(path, [h.strip().lower() for h in header], records[1:], required, header_line)


def _check_degrees(table: _Table, column: str, check: bool = True) -> None:
    if not check:
        return
    alpha = table.columns[column]
    if len(alpha) >= 3 and np.ptp(alpha) > 0 and np.max(np.abs(alpha)) <= RADIAN_LIKE_LIMIT_DEG:
        raise DataFormatError(
            f"{table.path}: column '{column}' (lines {table.line_of(0)}-{table.line_of(len(alpha) - 1)}): "
            f"all |values| <= {RADIAN_LIKE_LIMIT_DEG} deg (max {np.max(np.abs(alpha)):.4g}); this looks like "
            f"radians, but degrees are expected (if it really is degrees: --no-radians-check on the command "
            f"line, check_radians=False in Python)")


def _check_increasing(table: _Table, column: str, strict: bool = True) -> None:
    values = table.columns[column]
    steps = np.diff(values)
    bad = np.flatnonzero(steps <= 0 if strict else steps < 0)
    if bad.size:
        row = int(bad[0]) + 1
        raise DataFormatError(
            f"{table.path}: line {table.line_of(row)}, column '{column}': not increasing "
            f"({values[row - 1]:.6g} then {values[row]:.6g})")


#: A periodic record may leave at most this many nominal spacings 2 pi / N between printed phases.
MAX_PHASE_GAP_SPACINGS = 2.5
#: Printed phases may differ from the uniform 2 pi n / N by this fraction of a spacing plus
#: PHASE_PRINT_TOLERANCE_RAD (the Glasgow files print 2 decimals: +-0.005 rad).
MAX_PHASE_OFFSET_SPACINGS = 0.5
PHASE_PRINT_TOLERANCE_RAD = 0.006


def _check_one_uniform_cycle(table: _Table, column: str) -> None:
    """A periodic record is taken as N uniform samples of one cycle, t_n = n / (N f): check the
    printed phase against that (monotone is checked before): it starts within one spacing of 0,
    ends within one spacing of 2 pi, leaves no gap wider than a few spacings, and every sample
    lies where uniform spacing puts it."""
    phase = table.columns[column]
    n = len(phase)
    spacing = 2 * math.pi / n
    rounding = PHASE_PRINT_TOLERANCE_RAD
    if phase[-1] - phase[0] >= 2 * math.pi:
        raise DataFormatError(f"{table.path}: line {table.line_of(n - 1)}, column '{column}': spans more than one "
                              f"cycle ({phase[0]:.6g} to {phase[-1]:.6g} rad)")
    if phase[0] > spacing + rounding or phase[-1] < 2 * math.pi - 2 * spacing - rounding:
        row = 0 if phase[0] > spacing + rounding else n - 1
        raise DataFormatError(
            f"{table.path}: line {table.line_of(row)}, column '{column}': {n} samples cover {phase[0]:.4g} to "
            f"{phase[-1]:.4g} rad, not one cycle 0 to 2 pi (uniform spacing 2 pi / {n} = {spacing:.4g} rad "
            f"is assumed); a short or truncated record")
    gaps = np.diff(phase)
    widest = int(np.argmax(gaps))
    if gaps[widest] > MAX_PHASE_GAP_SPACINGS * spacing + rounding:
        raise DataFormatError(
            f"{table.path}: line {table.line_of(widest + 1)}, column '{column}': gap of {gaps[widest]:.4g} rad "
            f"after {phase[widest]:.4g} rad, {gaps[widest] / spacing:.1f} nominal spacings (2 pi / {n}); "
            f"samples are missing, so uniform spacing would misplace them")
    offset = np.abs(phase - (phase[0] + spacing * np.arange(n)))
    worst = int(np.argmax(offset))
    if offset[worst] > MAX_PHASE_OFFSET_SPACINGS * spacing + rounding:
        raise DataFormatError(
            f"{table.path}: line {table.line_of(worst)}, column '{column}': printed phase {phase[worst]:.4g} rad, "
            f"but uniform spacing puts sample {worst + 1} of {n} at {phase[0] + spacing * worst:.4g} rad; the "
            f"samples are not uniform in phase")


# ----------------------------------------------------------------------------------------
# polars
# ----------------------------------------------------------------------------------------
def _make_polar(table: _Table, alpha_column: str, names: dict[str, str], mirror_symmetric: bool,
                check_radians: bool, reynolds=None, description="") -> Polar:
    _check_degrees(table, alpha_column, check_radians)
    order = np.argsort(table.columns[alpha_column], kind="stable")
    sorted_table = _Table(table.path, {k: v[order] for k, v in table.columns.items()},
                          {k: v[order] for k, v in table.lines.items()})
    _check_increasing(sorted_table, alpha_column)  # duplicates of alpha are an error
    col = sorted_table.columns
    cm = col[names["cm"]] if names.get("cm") in col else None
    polar = Polar(alpha=np.radians(col[alpha_column]), cl=col[names["cl"]], cd=col[names["cd"]], cm=cm,
                  source=table.path, reynolds=reynolds, description=description)
    return mirror_symmetric_polar(polar) if mirror_symmetric else polar


def mirror_symmetric_polar(polar: Polar) -> Polar:
    """Complete 0..180 deg data of a symmetric section to -180..180 deg (explicit, never silent).

    cl(-a) = -cl(a), cd(-a) = cd(a), cm(-a) = -cm(a).  The input must not contain negative
    angles.
    """
    if np.any(polar.alpha < -1e-12):
        raise ValueError(f"{polar.source}: mirroring needs 0..180 deg data; found alpha down to "
                         f"{polar.alpha_deg.min():.3g} deg")
    inner = (polar.alpha > 1e-12) & (polar.alpha < math.pi - 1e-12)  # 0 and 180 deg are not copied
    order = np.flatnonzero(inner)[::-1]

    def mirrored(values, sign):
        return np.concatenate([sign * values[order], values])

    return replace(polar, alpha=mirrored(polar.alpha, -1.0), cl=mirrored(polar.cl, -1.0),
                   cd=mirrored(polar.cd, 1.0), cm=None if polar.cm is None else mirrored(polar.cm, -1.0),
                   mirrored=True, description=(polar.description + " (mirrored from 0..180 deg)").strip())


def read_polar_csv(path, mirror_symmetric: bool = False, check_radians: bool = True) -> Polar:
    """CSV with header ``alpha_deg,cl,cd[,cm]`` (extra columns ignored)."""
    table = _read_csv_table(path, ("alpha_deg", "cl", "cd"))
    return _make_polar(table, "alpha_deg", {"cl": "cl", "cd": "cd", "cm": "cm"}, mirror_symmetric,
                       check_radians)


def _numeric_fields(line: str) -> list[str] | None:
    fields = line.replace(",", " ").split()
    if not fields:
        return None
    try:
        [float(f) for f in fields]
    except ValueError:
        return None
    return fields


def read_aerodyn_polar(path, table_number: int = 1, mirror_symmetric: bool = False,
                       check_radians: bool = True) -> Polar:
    """AeroDyn polar file: v15 (``NumAlf`` then rows alpha cl cd [cm]) or a v13-style block.

    Without a ``NumAlf`` line, the first contiguous block of rows with >= 3 numbers is read.
    """
    path, lines = _read_text(path)
    rows: list[tuple[int, list[str]]] = []
    reynolds = None
    num_alf_seen = 0
    for i, line in enumerate(lines):
        if re.search(r"\bRe\b", line) and reynolds is None:
            fields = _numeric_fields(line.split()[0]) if line.split() else None
            if fields:
                reynolds = float(fields[0]) * 1e6  # AeroDyn gives Re in millions
        if re.search(r"\bNumAlf\b", line, re.IGNORECASE):
            num_alf_seen += 1
            if num_alf_seen != table_number:
                continue
            try:
                count = int(float(line.split()[0]))
            except ValueError:
                raise DataFormatError(f"{path}: line {i + 1}, column 'NumAlf': not a number") from None
            j = i + 1
            while j < len(lines) and len(rows) < count:
                fields = _numeric_fields(lines[j])
                tokens = lines[j].replace(",", " ").split()
                if fields is not None and len(fields) >= 3:
                    rows.append((j + 1, fields))
                elif fields is not None:
                    missing_col = ("alpha", "cl", "cd")[len(fields)]
                    raise DataFormatError(f"{path}: line {j + 1}, column '{missing_col}': missing value "
                                          f"({len(fields)} numbers, expected alpha, cl, cd[, cm])")
                elif tokens and re.match(r"^[-+.\d]", tokens[0]):
                    # a data row with a non-number in it (header/units lines start with '!' or a name)
                    bad = next(t for t in tokens if _numeric_fields(t) is None)
                    col = ("alpha", "cl", "cd", "cm")[min(tokens.index(bad), 3)]
                    raise DataFormatError(f"{path}: line {j + 1}, column '{col}': not a number: {bad!r}")
                elif rows:
                    break  # the table ended early: reported below against NumAlf
                j += 1
            if len(rows) < count:
                raise DataFormatError(f"{path}: line {i + 1}, column 'NumAlf': {count} rows announced, "
                                      f"{len(rows)} found")
            break
    if not num_alf_seen:
        for i, line in enumerate(lines):
            fields = _numeric_fields(line)
            if fields is not None and len(fields) >= 3:
                rows.append((i + 1, fields))
            elif rows:
                break
    if not rows:
        raise DataFormatError(f"{path}: no AeroDyn polar table found (no 'NumAlf' line, no rows of at least "
                              f"3 numbers alpha, cl, cd)")
    width = min(len(f) for _, f in rows)
    header = ["alpha", "cl", "cd", "cm"][: max(3, min(width, 4))]
    table = _rows_to_table(path, header, [(n, f[: len(header)]) for n, f in rows], ("alpha", "cl", "cd"),
                           rows[0][0])
    return _make_polar(table, "alpha", {"cl": "cl", "cd": "cd", "cm": "cm"}, mirror_symmetric,
                       check_radians, reynolds=reynolds)


def read_xfoil_polar(path, mirror_symmetric: bool = False, check_radians: bool = True) -> Polar:
    """XFOIL polar save file or UIUC polar text: a header line naming alpha, CL, CD[, CM]."""
    path, lines = _read_text(path)
    header_index = None
    for i, line in enumerate(lines):
        tokens = [t.lower() for t in line.replace(",", " ").split()]
        if "alpha" in tokens and "cl" in tokens and "cd" in tokens:
            header_index = i
            names = tokens
            break
    if header_index is None:
        raise DataFormatError(f"{path}: no header line naming 'alpha', 'CL' and 'CD' (XFOIL/UIUC polar)")
    reynolds = None
    match = re.search(r"Re\s*=\s*([\d.]+)\s*e\s*([\d]+)", "\n".join(lines[:header_index]))
    if match:
        reynolds = float(match.group(1)) * 10 ** int(match.group(2))
    rows = []
    for j in range(header_index + 1, len(lines)):
        text = lines[j].strip()
        if not text or set(text) <= set("- "):
            continue
        rows.append((j + 1, text.replace(",", " ").split()))
    table = _rows_to_table(path, names, rows, ("alpha", "cl", "cd"), header_index + 1)
    return _make_polar(table, "alpha", {"cl": "cl", "cd": "cd", "cm": "cm"}, mirror_symmetric,
                       check_radians, reynolds=reynolds)


def read_polar(path, mirror_symmetric: bool = False, check_radians: bool = True) -> Polar:
    """Read a polar of any supported format (``.csv`` -> CSV, ``.dat`` with NumAlf -> AeroDyn,
    else XFOIL/UIUC)."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        return read_polar_csv(path, mirror_symmetric, check_radians)
    _, lines = _read_text(path)
    if any(re.search(r"\bNumAlf\b", line, re.IGNORECASE) for line in lines):
        return read_aerodyn_polar(path, mirror_symmetric=mirror_symmetric, check_radians=check_radians)
    if any("alpha" in line.lower() and "cl" in line.lower().split() for line in lines):
        return read_xfoil_polar(path, mirror_symmetric, check_radians)
    return read_aerodyn_polar(path, mirror_symmetric=mirror_symmetric, check_radians=check_radians)


# ----------------------------------------------------------------------------------------
# time histories
# ----------------------------------------------------------------------------------------
def _make_time_history(table: _Table, time, alpha_deg, coefficients: dict, *, frequency_hz, semichord,
                       airspeed, periodic, check_radians, alpha_column, **metadata) -> TimeHistory:
    if not (semichord > 0 and airspeed > 0):
        raise ValueError(f"{table.path}: semichord and airspeed must be > 0 (got {semichord}, {airspeed})")
    _check_degrees(_Table(table.path, {alpha_column: alpha_deg}, table.lines), alpha_column, check_radians)
    alpha = np.radians(alpha_deg)
    cn, ct = coefficients.get("cn"), coefficients.get("ct")
    cl, cd = coefficients.get("cl"), coefficients.get("cd")
    if cl is None:
        if cn is None or ct is None:
            raise DataFormatError(f"{table.path}: line {table.line_of(0) - 1} (header): need columns 'cl' "
                                  f"(and 'cd') or 'cn' and 'ct'")
        cl, cd = normal_chord_to_lift_drag(alpha, cn, ct)
    k = None if frequency_hz is None else reduced_frequency(frequency_hz, semichord, airspeed)
    return TimeHistory(time=np.asarray(time, dtype=float), alpha=alpha, cl=cl, cd=cd,
                       cm=coefficients.get("cm"), cn=cn, ct=ct, frequency_hz=frequency_hz,
                       reduced_frequency=k, semichord=semichord, airspeed=airspeed, periodic=periodic,
                       source=table.path, **metadata)


def read_time_history_csv(path, *, semichord: float, airspeed: float, frequency_hz: float | None = None,
                          uniform_phase: bool = False, check_radians: bool = True, **metadata) -> TimeHistory:
    """CSV time history: ``time_s`` or ``phase_rad`` (then ``frequency_hz`` is needed),
    ``alpha_deg``, and ``cl[,cd]`` or ``cn,ct``; ``cm`` optional.

    With a phase column, t = phase / (2 pi f) and the record is taken as one periodic cycle;
    ``uniform_phase`` replaces the printed phase by uniform spacing 1/(N f).
    """
    table = _read_csv_table(path, ("alpha_deg",))
    col = table.columns
    if "time_s" in col:
        time_column = "time_s"
        time = col["time_s"]
        periodic = False
    elif "phase_rad" in col:
        time_column = "phase_rad"
        if frequency_hz is None or not frequency_hz > 0:
            raise DataFormatError(f"{table.path}: column 'phase_rad' needs frequency_hz > 0 (got {frequency_hz})")
        periodic = True
        time = (np.arange(len(col["phase_rad"])) / (len(col["phase_rad"]) * frequency_hz) if uniform_phase
                else col["phase_rad"] / (2 * math.pi * frequency_hz))
    else:
        raise DataFormatError(f"{table.path}: line {table.line_of(0) - 1} (header): missing column 'time_s' "
                              f"or 'phase_rad'; found {list(col)}")
    _check_increasing(table, time_column)
    if time_column == "phase_rad":
        _check_one_uniform_cycle(table, "phase_rad")
    if "cl" not in col and not ("cn" in col and "ct" in col):
        raise DataFormatError(f"{table.path}: line {table.line_of(0) - 1} (header): missing column 'cl' "
                              f"or columns 'cn' and 'ct'; found {list(col)}")
    coefficients = {name: col[name] for name in ("cl", "cd", "cm", "cn", "ct") if name in col}
    return _make_time_history(table, time, col["alpha_deg"], coefficients, frequency_hz=frequency_hz,
                              semichord=semichord, airspeed=airspeed, periodic=periodic,
                              check_radians=check_radians, alpha_column="alpha_deg", **metadata)


def read_openfoam_force_coefficients(path, *, alpha_deg, semichord: float, airspeed: float,
                                     frequency_hz: float | None = None, check_radians: bool = True,
                                     **metadata) -> TimeHistory:
    """OpenFOAM ``forceCoeffs`` output (``coefficient.dat`` or older ``forceCoeffs.dat``).

    The header is the last ``#`` line (``# Time Cd ... Cl ... CmPitch ...``).  Cl, Cd are
    relative to the liftDir/dragDir of the function object (fixed wind axes for a pitching
    aerofoil).  The file holds no angle: ``alpha_deg`` is an array (one per row) or a callable
    of time in seconds.
    """
    path, lines = _read_text(path)
    header, header_line, rows = None, None, []
    for i, line in enumerate(lines):
        text = line.strip()
        if text.startswith("#"):
            tokens = text.lstrip("#").split()
            if tokens and tokens[0].lower() == "time":
                header, header_line = [t.lower() for t in tokens], i + 1
        elif text:
            rows.append((i + 1, text.split()))
    if header is None:
        raise DataFormatError(f"{path}: no '# Time ...' header line (OpenFOAM forceCoeffs)")
    aliases = {"cmpitch": "cm", "cm": "cm", "cl": "cl", "cd": "cd", "time": "time"}
    header = [aliases.get(h, h) for h in header]
    table = _rows_to_table(path, header, rows, ("time", "cl", "cd"), header_line)
    _check_increasing(table, "time")
    time = table.columns["time"]
    alpha = np.asarray(alpha_deg(time) if callable(alpha_deg) else alpha_deg, dtype=float)
    if alpha.shape != time.shape:
        raise ValueError(f"{path}: alpha_deg has {alpha.size} values for {time.size} rows")
    if not np.all(np.isfinite(alpha)):
        row = int(np.flatnonzero(~np.isfinite(alpha))[0])
        raise DataFormatError(f"{path}: line {table.line_of(row)}, column 'alpha_deg' (supplied): value is "
                              f"{alpha[row]!r} (not finite)")
    coefficients = {name: table.columns[name] for name in ("cl", "cd", "cm") if name in table.columns}
    return _make_time_history(table, time, alpha, coefficients, frequency_hz=frequency_hz, semichord=semichord,
                              airspeed=airspeed, periodic=False, check_radians=check_radians,
                              alpha_column="alpha_deg", **metadata)


# ----------------------------------------------------------------------------------------
# Glasgow dynamic-stall database
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GlasgowRun:
    """Metadata of one Glasgow run from the run index."""

    run: str
    mean_deg: float
    amplitude_deg: float
    frequency_hz: float
    reynolds: float
    mach: float
    reduced_frequency: float
    airspeed: float


def glasgow_run_metadata(run: str, index_path) -> GlasgowRun:
    """Look run number ``run`` up in the Glasgow run index (``glasgow_runs_index.csv``)."""
    index_path = Path(index_path)
    _, lines = _read_text(index_path)
    reader = csv.DictReader(lines)
    needed = ("run", "rib8_mean_deg", "rib9_amp_deg", "rib10_freq_Hz", "rib20_Re", "rib21_Mach", "rib22_k",
              "rib23_V_m_s")
    missing = [name for name in needed if name not in (reader.fieldnames or [])]
    if missing:
        raise DataFormatError(f"{index_path}: line 1 (header): missing column(s) {missing}")
    for line, row in enumerate(reader, start=2):
        if row["run"].strip() == str(run):
            v = {name: _parse_number(row[name], str(index_path), line, name) for name in needed[1:]}
            return GlasgowRun(run=str(run), mean_deg=v["rib8_mean_deg"], amplitude_deg=v["rib9_amp_deg"],
                              frequency_hz=v["rib10_freq_Hz"], reynolds=v["rib20_Re"], mach=v["rib21_Mach"],
                              reduced_frequency=v["rib22_k"], airspeed=v["rib23_V_m_s"])
    raise ValueError(f"{index_path}: run {run} is not in the Glasgow run index")


def read_glasgow_run(path, index_path=None) -> TimeHistory:
    """A Glasgow run CSV (``phase_rad,alpha_deg,cn,ct,cm``; file name ends with the run number).

    Frequency, speed, Re and Mach come from the run index ``index_path`` (default:
    ``glasgow_runs_index.csv`` beside the file; the shipped one is
    ``gkflight.cases.paths.GLASGOW_INDEX``); chord 0.55 m.  The phase is printed to 2
    decimals, so time uses the uniform spacing 1/(N f).
    """
    path = Path(path)
    match = re.search(r"(\d{6,})\D*$", path.stem)
    if not match:
        raise ValueError(f"{path}: file name does not end with a Glasgow run number")
    if index_path is None:
        index_path = path.parent / GLASGOW_INDEX_NAME
        if not index_path.is_file():
            raise FileNotFoundError(f"{path}: no Glasgow run index {GLASGOW_INDEX_NAME} beside the file; pass "
                                    f"index_path (the shipped index is gkflight.cases.paths.GLASGOW_INDEX)")
    meta = glasgow_run_metadata(match.group(1), index_path)
    record = read_time_history_csv(path, semichord=GLASGOW_CHORD / 2, airspeed=meta.airspeed,
                                   frequency_hz=meta.frequency_hz, uniform_phase=True, reynolds=meta.reynolds,
                                   mach=meta.mach,
                                   description=f"Glasgow run {meta.run}: {meta.mean_deg:g} +- "
                                               f"{meta.amplitude_deg:g} deg, k {meta.reduced_frequency:.4g}")
    return record


# ----------------------------------------------------------------------------------------
# sidecar metadata of a generic time history: run.csv -> run.meta.json
# ----------------------------------------------------------------------------------------
RECORD_METADATA_KEYS = ("semichord_m", "airspeed_m_s", "reynolds", "section", "motion", "source")
MOTION_KEYS = ("kind", "alpha_mean_deg", "alpha_amplitude_deg", "reduced_frequency")


@dataclass(frozen=True)
class RecordMetadata:
    """What a force history needs besides its columns (sidecar ``run.meta.json`` of ``run.csv``).

    ``motion``: None or {"kind": "sinusoid", "alpha_mean_deg", "alpha_amplitude_deg",
    "reduced_frequency"}: alpha = mean + amplitude sin(omega t), k = omega b / U.
    Missing entries are None (or ""); :func:`read_record` lets options fill them.
    """

    semichord_m: float | None = None
    airspeed_m_s: float | None = None
    reynolds: float | None = None
    section: str = ""
    motion: dict | None = None
    source: str = ""
    path: str = ""

    @property
    def frequency_hz(self) -> float | None:
        """f = k U / (2 pi b) of the motion, when motion, semichord and airspeed are known."""
        if self.motion is None or self.semichord_m is None or self.airspeed_m_s is None:
            return None
        return self.motion["reduced_frequency"] * self.airspeed_m_s / (2 * math.pi * self.semichord_m)

    def to_dict(self) -> dict:
        return {key: getattr(self, key) for key in RECORD_METADATA_KEYS}


def record_metadata_path(record_path) -> Path:
    """The sidecar of ``run.csv`` (or ``run.dat``): ``run.meta.json`` beside it."""
    record_path = Path(record_path)
    return record_path.with_name(record_path.stem + ".meta.json")


def _metadata_number(value, where: str, key: str, positive: bool = True) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or (
            positive and value <= 0):
        raise DataFormatError(f"{where}: field '{key}' must be a {'positive ' if positive else ''}finite number"
                              f"{' or null' if key == 'reynolds' else ''}, got {value!r}")
    return float(value)


def _metadata_motion(motion, where: str) -> dict | None:
    if motion is None:
        return None
    if hasattr(motion, "alpha_mean_deg") and not isinstance(motion, dict):  # a PitchingMotion
        motion = {"kind": "sinusoid", "alpha_mean_deg": motion.alpha_mean_deg,
                  "alpha_amplitude_deg": motion.alpha_amplitude_deg, "reduced_frequency": motion.reduced_frequency}
    if not isinstance(motion, dict):
        raise DataFormatError(f"{where}: field 'motion' must be an object {list(MOTION_KEYS)} or null, got {motion!r}")
    unknown = sorted(set(motion) - set(MOTION_KEYS))
    missing = [key for key in MOTION_KEYS if key not in motion]
    if unknown or missing:
        raise DataFormatError(f"{where}: field 'motion': unknown key(s) {unknown}, missing key(s) {missing}; "
                              f"expected {list(MOTION_KEYS)}")
    if motion["kind"] != "sinusoid":
        raise DataFormatError(f"{where}: field 'motion.kind' must be 'sinusoid', got {motion['kind']!r}")
    return {"kind": "sinusoid",
            "alpha_mean_deg": _metadata_number(motion["alpha_mean_deg"], where, "motion.alpha_mean_deg", False),
            "alpha_amplitude_deg": _metadata_number(motion["alpha_amplitude_deg"], where, "motion.alpha_amplitude_deg",
                                                    False),
            "reduced_frequency": _metadata_number(motion["reduced_frequency"], where, "motion.reduced_frequency")}


def _metadata_text(value, where: str, key: str) -> str:
    if value is None:
        return ""
    if not isinstance(value, str):
        raise DataFormatError(f"{where}: field '{key}' must be a string, got {value!r}")
    return value


def _record_metadata(data: dict, where: str) -> RecordMetadata:
    if not isinstance(data, dict):
        raise DataFormatError(f"{where}: expected a JSON object with keys {list(RECORD_METADATA_KEYS)}")
    unknown = sorted(set(data) - set(RECORD_METADATA_KEYS))
    if unknown:
        raise DataFormatError(f"{where}: unknown field(s) {unknown}; known: {list(RECORD_METADATA_KEYS)}")
    return RecordMetadata(semichord_m=_metadata_number(data.get("semichord_m"), where, "semichord_m"),
                          airspeed_m_s=_metadata_number(data.get("airspeed_m_s"), where, "airspeed_m_s"),
                          reynolds=_metadata_number(data.get("reynolds"), where, "reynolds"),
                          section=_metadata_text(data.get("section"), where, "section"),
                          motion=_metadata_motion(data.get("motion"), where),
                          source=_metadata_text(data.get("source"), where, "source"), path=where)


def write_record_metadata(record_path, *, semichord_m: float, airspeed_m_s: float, reynolds: float | None = None,
                          section: str = "", motion=None, source: str = "") -> Path:
    """Write the sidecar ``run.meta.json`` of the record ``run.csv`` (checked as it is read back;
    ``motion`` a dict or a :class:`gkflight.dynamics.pitching.PitchingMotion`); returns its path."""
    path = record_metadata_path(record_path)
    metadata = _record_metadata({"semichord_m": semichord_m, "airspeed_m_s": airspeed_m_s, "reynolds": reynolds,
                                 "section": section, "motion": _metadata_motion(motion, str(path)),
                                 "source": source}, str(path))
    if metadata.semichord_m is None or metadata.airspeed_m_s is None:
        raise DataFormatError(f"{path}: semichord_m and airspeed_m_s are required")
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(json.dumps(metadata.to_dict(), indent=2) + "\n")
    temporary.replace(path)  # never a half-written sidecar
    return path


def read_record_metadata(path) -> RecordMetadata:
    """Read and check a sidecar (``DataFormatError`` naming the file, and the line for bad JSON)."""
    path, lines = _read_text(path)
    try:
        data = json.loads("\n".join(lines))
    except json.JSONDecodeError as error:
        raise DataFormatError(f"{path}: line {error.lineno}, column {error.colno}: not valid JSON ({error.msg})") from None
    return _record_metadata(data, path)


def read_record(path, *, semichord: float | None = None, airspeed: float | None = None,
                frequency_hz: float | None = None, alpha_deg=None, glasgow_index=None,
                check_radians: bool = True) -> TimeHistory:
    """A time history by file.

    * Glasgow run CSVs (``glasgow_*.csv`` without a sidecar): metadata from the run index
      beside the file, else ``glasgow_index``; the other options do not apply.
    * Other CSVs (:func:`read_time_history_csv`) and OpenFOAM ``.dat``
      (:func:`read_openfoam_force_coefficients`): semichord, airspeed, Reynolds number and
      motion from the sidecar ``run.meta.json`` (:func:`read_record_metadata`), each overridden
      by the option given here; frequency_hz from the option or the sidecar's motion.  A
      ``.dat`` file holds no angle: ``alpha_deg`` or the sidecar's sinusoid gives it.
    A ``DataFormatError`` names the record and its sidecar when neither gives what is needed.
    """
    path = Path(path)
    sidecar = record_metadata_path(path)
    if path.suffix.lower() == ".csv" and path.stem.lower().startswith("glasgow") and not sidecar.is_file():
        local = path.parent / GLASGOW_INDEX_NAME
        return read_glasgow_run(path, None if local.is_file() or glasgow_index is None else glasgow_index)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    meta = read_record_metadata(sidecar) if sidecar.is_file() else RecordMetadata()
    semichord = meta.semichord_m if semichord is None else semichord
    airspeed = meta.airspeed_m_s if airspeed is None else airspeed
    missing = [name for name, value, option in (("semichord_m", semichord, "--semichord-m"),
                                                ("airspeed_m_s", airspeed, "--airspeed-m-s")) if value is None]
    if missing:
        where = f"its sidecar {sidecar} has no {' or '.join(missing)}" if sidecar.is_file() else f"no sidecar {sidecar}"
        options = " and ".join({"semichord_m": "--semichord-m", "airspeed_m_s": "--airspeed-m-s"}[m] for m in missing)
        raise DataFormatError(f"{path}: a generic time history needs {' and '.join(missing)}: {where}, and no "
                              f"{options} given (write the sidecar with "
                              f"gkflight.identification.data.write_record_metadata)")
    resolved = replace(meta, semichord_m=float(semichord), airspeed_m_s=float(airspeed))
    if frequency_hz is None:
        frequency_hz = resolved.frequency_hz
    details = {"reynolds": meta.reynolds,
               "description": "; ".join(t for t in (meta.section, meta.source) if t)}
    if path.suffix.lower() == ".csv":
        return read_time_history_csv(path, semichord=resolved.semichord_m, airspeed=resolved.airspeed_m_s,
                                     frequency_hz=frequency_hz, check_radians=check_radians, **details)
    if alpha_deg is None:
        if meta.motion is None:
            raise DataFormatError(f"{path}: an OpenFOAM force file holds no angle: give alpha_deg or a sinusoid "
                                  f"'motion' in the sidecar {sidecar}")
        motion = meta.motion
        omega = 2 * math.pi * frequency_hz

        def alpha_deg(time):  # alpha = mean + amplitude sin(omega t), as PitchingMotion
            return motion["alpha_mean_deg"] + motion["alpha_amplitude_deg"] * np.sin(omega * np.asarray(time))
    return read_openfoam_force_coefficients(path, alpha_deg=alpha_deg, semichord=resolved.semichord_m,
                                            airspeed=resolved.airspeed_m_s, frequency_hz=frequency_hz,
                                            check_radians=check_radians, **details)
