"""Timing helper shared by the benchmark scripts."""
import time


def best_of(function, repeats=3):
    """Shortest wall time (s) of ``repeats`` calls of ``function()`` (the least disturbed run)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)
