"""Helpers shared by the benchmark scripts: timing, and the one writer of ``benchmarks/RESULTS.md``.

Every ``bench_*.py`` runs inside ``recorded(section)``: what the script prints is shown as usual
and, when the run finishes without an error, ``record_results`` writes the script's own section
of RESULTS.md: the date (UTC), the machine (CPU model, cores, memory), the load average at the
start and at the end, the command and the printed lines, then the section's earlier content
(earlier runs, notes).  Other sections are left as they are.
"""
from __future__ import annotations

import contextlib
import datetime
import io
import os
import platform
import re
import sys
import time
from pathlib import Path

__all__ = ["RESULTS", "best_of", "machine", "record_results", "recorded"]

RESULTS = Path(__file__).resolve().parent / "RESULTS.md"
#: A section not yet in RESULTS.md goes just above this line (or at the end when it is absent).
NEW_SECTIONS_ABOVE = "<!-- new sections above this line -->"


def best_of(function, repeats=3):
    """Shortest wall time (s) of ``repeats`` calls of ``function()`` (the least disturbed run)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def _read(path: str) -> str:
    try:
        return Path(path).read_text(errors="replace")
    except OSError:
        return ""


def machine() -> str:
    """One line: CPU model, logical cores, memory, Python and platform (Linux /proc; others fall back)."""
    model = re.search(r"^model name\s*:\s*(.+)$", _read("/proc/cpuinfo"), re.MULTILINE)
    memory = re.search(r"^MemTotal:\s*(\d+) kB", _read("/proc/meminfo"), re.MULTILINE)
    cpu = model.group(1).strip() if model else (platform.processor() or platform.machine())
    mem = f"{int(memory.group(1)) / 2**20:.1f} GiB" if memory else "memory unknown"
    return (f"{cpu}, {os.cpu_count()} logical cores, {mem}; Python {platform.python_version()}, "
            f"{platform.system()} {platform.release()}")


def _load() -> str:
    try:
        return " / ".join(f"{value:.2f}" for value in os.getloadavg()) + " (1 / 5 / 15 min)"
    except OSError:
        return "unknown"


def _markers(section: str) -> tuple[str, str]:
    return f"<!-- results: {section} -->", f"<!-- end results: {section} -->"


def record_results(section: str, rows, *, load_start: str | None = None, command: str | None = None,
                   path: Path | str = RESULTS) -> Path:
    """Write ``section`` of ``path`` (added if absent): the date (UTC), the machine, the load
    average at the start (``load_start``, as ``recorded`` measures it) and now, the command and ``rows``
    (the lines the benchmark printed), then what the section held before (its earlier runs and the
    notes on them, under "### Earlier: ..."), so that no measurement is lost.  Written atomically;
    returns the path."""
    path = Path(path)
    begin, end = _markers(section)
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = [begin, f"## {section}", "",
             f"- date: {now}",
             f"- machine: {machine()}",
             f"- load average: {load_start or 'not measured'} at the start, {_load()} at the end",
             f"- command: `{command or ' '.join(['python', *sys.argv])}`",
             "", "```", *[str(row).rstrip() for row in rows], "```", end]
    text = path.read_text() if path.exists() else "# Benchmark results\n"
    pattern = re.compile(re.escape(begin) + r"(.*?)" + re.escape(end), re.DOTALL)
    found = pattern.search(text)
    if found:
        before = found.group(1).strip("\n").split("\n")
        if before and before[0] == f"## {section}":
            before = before[1:]
        before = "\n".join(before).strip("\n")
        if before:
            lines[-1:-1] = ["", f"### Earlier: {section}", "", before]
    block = "\n".join(lines)
    if found:
        text = pattern.sub(lambda _: block, text, count=1)
    elif NEW_SECTIONS_ABOVE in text:
        text = text.replace(NEW_SECTIONS_ABOVE, block + "\n\n" + NEW_SECTIONS_ABOVE, 1)
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
    partial.write_text(text)
    os.replace(partial, path)
    return path


class _Tee(io.TextIOBase):
    """Writes to the real stream and keeps a copy (the lines recorded in RESULTS.md)."""

    def __init__(self, stream):
        self.stream, self.copy = stream, io.StringIO()

    def write(self, text):
        self.copy.write(text)
        return self.stream.write(text)

    def flush(self):
        self.stream.flush()


@contextlib.contextmanager
def recorded(section: str, path: Path | str = RESULTS):
    """Run a benchmark's body, printing as usual; at a clean exit, ``record_results(section, printed lines)``.
    A run that raises (or is interrupted) leaves RESULTS.md unchanged."""
    load_start = _load()
    tee = _Tee(sys.stdout)
    sys.stdout = tee
    try:
        yield
    finally:
        sys.stdout = tee.stream
    written = record_results(section, tee.copy.getvalue().splitlines(), load_start=load_start, path=path)
    print(f"recorded in {written} (section {section!r})")
