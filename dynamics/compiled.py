"""C compilation of CasADi Functions, cached on disk with verified entries.

``compile_function(f)`` C-generates ``f``, compiles it once (gcc/cc/clang, ``COMPILE_FLAGS``)
and loads the shared library with ``casadi.external``.  The cache (``$GKFLIGHT_CACHE``, default
``~/.cache/gkflight``) holds, per entry, ``NAME_KEY.so`` and ``NAME_KEY.so.sha256`` (JSON:
sha256 and size of the library, flags, compiler), KEY a hash of the flags and the generated
code.  Entries are written atomically (temporary file in the cache folder, then
``os.replace``: a reader sees a whole library or none), the library before its record, and one
process at a time builds an entry (a lock file beside it), so concurrent runs compiling the
same entry all succeed and compile it once.  Before loading, the library's size and checksum
are compared with the record (a truncated library loaded by dlopen crashes the process with
SIGBUS, so this check comes first); on a mismatch, a missing record or a load failure, the
entry is deleted and rebuilt, with one warning saying so.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import subprocess
import tempfile
import time
import warnings
from contextlib import contextmanager
from typing import Callable, Optional, Sequence

import casadi as ca

try:  # POSIX; elsewhere entries are still written atomically, just not locked
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None

__all__ = ["COMPILE_FLAGS", "PORTABLE_FLAGS", "LARGE_CODE_BYTES", "LARGE_CODE_FLAGS", "flags_for",
           "default_cache_dir", "entry_problem", "available_cpus", "compile_jobs", "find_compiler", "compile_library",
           "generate_code",
           "compile_function"]

log = logging.getLogger(__name__)

#: -O3 -march=native: more aircraft steps/s than -O2 (measured by benchmarks/bench_aircraft.py).
#: The library is cached per machine (``~/.cache/gkflight``), so native code is safe there.
COMPILE_FLAGS = ("-O3", "-march=native")
PORTABLE_FLAGS = ("-O2",)  # for a compiler without -march=native
#: Generated C above this size is compiled with ``LARGE_CODE_FLAGS``: gcc's time grows faster than
#: linearly with the size of one function (the Jacobian of a many-strip step compiles far faster at
#: -O1 than at -O3), while -O1 code of these straight-line SX functions runs only a little slower
#: than -O3 (benchmarks/bench_aircraft.py measures both).
LARGE_CODE_BYTES = 800_000
LARGE_CODE_FLAGS = ("-O1", "-march=native")


def flags_for(code: str) -> tuple:
    """Compiler flags for generated C ``code``: ``COMPILE_FLAGS``, or ``LARGE_CODE_FLAGS`` when large."""
    return LARGE_CODE_FLAGS if len(code) > LARGE_CODE_BYTES else COMPILE_FLAGS


def default_cache_dir() -> str:
    """``$GKFLIGHT_CACHE``, else ``~/.cache/gkflight``."""
    return os.environ.get("GKFLIGHT_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "gkflight"))


def _sha256(path: str) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _write_atomically(path: str, data: bytes) -> None:
    """``path`` gets ``data`` whole or not at all (temporary file beside it, then os.replace)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", suffix=".tmp", dir=os.path.dirname(path))
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def entry_problem(lib: str) -> Optional[str]:
    """Why the cached library ``lib`` must not be loaded (None: it matches its record)."""
    record_path = lib + ".sha256"
    try:
        with open(record_path) as fh:
            record = json.load(fh)
        expected_size, expected_sha = int(record["bytes"]), str(record["sha256"])
    except FileNotFoundError:
        return "without its checksum record"
    except (OSError, ValueError, KeyError, TypeError):
        return f"with an unreadable checksum record {os.path.basename(record_path)}"
    size = os.path.getsize(lib)
    if size != expected_size:
        return f"{size} bytes instead of {expected_size} (truncated or replaced)"
    if _sha256(lib) != expected_sha:
        return "not matching its checksum (corrupted)"
    return None


def _remove_entry(lib: str) -> None:
    for path in (lib, lib + ".sha256"):
        try:
            os.unlink(path)
        except FileNotFoundError:
            pass


@contextmanager
def _entry_lock(lib: str):
    """Exclusive lock on ``lib`` (a ``.lock`` file beside it) while it is checked or built."""
    if fcntl is None:  # pragma: no cover
        yield
        return
    with open(lib + ".lock", "a") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def available_cpus(variable: str | None = None) -> int:
    """``$VARIABLE`` (a positive integer) when ``variable`` is given and set, else the CPUs this
    process may run on (``taskset -c 1`` gives 1)."""
    value = os.environ.get(variable) if variable else None
    if value:
        try:
            count = int(value)
        except ValueError:
            raise ValueError(f"{variable} must be a positive integer, got {value!r}") from None
        if count < 1:
            raise ValueError(f"{variable} must be a positive integer, got {value!r}")
        return count
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover
        return max(1, os.cpu_count() or 1)


def compile_jobs() -> int:
    """Parallel compiler processes for a multi-unit library: ``$GKFLIGHT_COMPILE_JOBS``, else the
    CPUs this process may run on (``available_cpus``)."""
    return available_cpus("GKFLIGHT_COMPILE_JOBS")


def _compile(compiler: str, units, name: str, lib: str) -> Optional[str]:
    """Compile the C sources ``units`` ((code, flags) each, at most ``compile_jobs()`` at a time,
    each falling back to ``PORTABLE_FLAGS``) into the shared library ``lib`` (+ record); the
    compiler's error or None."""
    with tempfile.TemporaryDirectory() as tmp:
        built = os.path.join(tmp, "lib.so")
        objects, pending, running, used = [], [], [], {}
        for i, (code, flags) in enumerate(units):
            src, obj = os.path.join(tmp, f"{name}_{i}.c"), os.path.join(tmp, f"{name}_{i}.o")
            with open(src, "w") as fh:
                fh.write(code)
            objects.append(obj)
            pending.append((i, src, obj, tuple(flags)))
        jobs = compile_jobs()

        def finish(job):
            i, src, obj, flags, proc = job
            proc.communicate()
            if proc.returncode != 0:
                flags = PORTABLE_FLAGS
                retry = subprocess.run([compiler, *flags, "-fPIC", "-c", src, "-o", obj], capture_output=True,
                                       text=True)
                if retry.returncode != 0:
                    return retry.stderr[:200]
            used[i] = list(flags)
            return None
        while pending or running:
            while pending and len(running) < jobs:
                i, src, obj, flags = pending.pop(0)
                running.append((i, src, obj, flags, subprocess.Popen(
                    [compiler, *flags, "-fPIC", "-c", src, "-o", obj], stdout=subprocess.PIPE,
                    stderr=subprocess.PIPE, text=True)))
            failure = finish(running.pop(0))
            if failure is not None:
                for job in running:
                    job[4].kill()
                    job[4].communicate()
                return failure
        used = [used[i] for i in range(len(objects))]
        link = subprocess.run([compiler, "-shared", *objects, "-o", built, "-lm"], capture_output=True, text=True)
        if link.returncode != 0:
            return link.stderr[:200]
        with open(built, "rb") as fh:
            data = fh.read()
    _write_atomically(lib, data)  # the library first: a record always describes a whole library
    record = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data),
              "flags": used[0] if len(used) == 1 else used, "compiler": compiler}
    _write_atomically(lib + ".sha256", (json.dumps(record, indent=1) + "\n").encode())
    return None


def find_compiler() -> Optional[str]:
    """gcc, cc or clang on the PATH (None: no C compiler)."""
    return shutil.which("gcc") or shutil.which("cc") or shutil.which("clang")


def compile_library(code, name: str, load: Callable[[str], object], cache_dir: Optional[str] = None,
                    flags: Sequence[str] = COMPILE_FLAGS, key_text: Optional[str] = None) -> object:
    """``load(path)`` of the shared library compiled from the C source ``code`` (cached, verified).

    ``code`` is one C source compiled with ``flags``, or a sequence of (source, flags) units
    compiled in parallel and linked into one library (e.g. a rarely called large function at a
    lower optimisation level).  The cache entry is ``NAME_KEY.so``, KEY a hash of the sources and
    their flags (content-keyed), written atomically under a lock and verified before loading
    (module docstring); flags fall back to ``PORTABLE_FLAGS``.  Raises RuntimeError when there is
    no compiler or the compilation fails.  With ``key_text`` (a complete description of what is
    compiled, e.g. a serialised Function plus the sources it is turned into) the key is its hash
    and ``code`` may be a callable returning the sources, called only to build a missing entry
    (a cache hit then costs no code generation).
    """
    compiler = find_compiler()
    if compiler is None:
        raise RuntimeError("no C compiler found (gcc, cc or clang)")
    cache_dir = cache_dir or default_cache_dir()
    try:
        os.makedirs(cache_dir, exist_ok=True)
    except (FileExistsError, NotADirectoryError) as error:  # the path (or a parent) is a file
        raise NotADirectoryError(error.errno, "the compile cache ($GKFLIGHT_CACHE, default ~/.cache/gkflight) "
                                 "must be a folder, but this path or a parent of it is a file", cache_dir) from None
    def sources():
        made = code() if callable(code) else code
        return [(made, tuple(flags))] if isinstance(made, str) else [(c, tuple(f)) for c, f in made]

    units = None if key_text is not None else sources()
    text = key_text if key_text is not None else "".join(" ".join(f) + c for c, f in units)
    key = hashlib.sha1(text.encode()).hexdigest()[:16]
    lib = os.path.join(cache_dir, f"{name}_{key}.so")
    with _entry_lock(lib):
        problem = entry_problem(lib) if os.path.exists(lib) else None
        if problem is None and os.path.exists(lib):
            try:
                loaded = load(lib)
                log.info("loaded %s from the compile cache", lib)
                return loaded
            except (RuntimeError, OSError) as error:
                problem = f"not loadable ({str(error).splitlines()[0][:120]})"
        if problem is not None:
            warnings.warn(f"compile cache: {lib} was {problem}; deleted it, rebuilding", stacklevel=3)
            _remove_entry(lib)
        start = time.perf_counter()
        failure = _compile(compiler, units if units is not None else sources(), name, lib)
        if failure is not None:
            raise RuntimeError(f"C compilation failed ({failure})")
        log.info("built %s in %.1f s", lib, time.perf_counter() - start)
        return load(lib)


def generate_code(functions, name: str) -> str:
    """C source of the CasADi Functions ``functions`` (one file, no header)."""
    with tempfile.TemporaryDirectory() as tmp:
        generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        for function in functions:
            generator.add(function)
        with open(generator.generate(tmp + os.sep)) as fh:
            return fh.read()


def compile_function(function: ca.Function, cache_dir: Optional[str] = None, flags=None) -> ca.Function:
    """C-generate ``function``, compile it once (cached, verified) and load it as an external.

    ``flags``: compiler flags (default ``flags_for`` the generated code: -O3 -march=native, -O1
    for very large code).

    Falls back to ``function`` (with a warning) when no C compiler is available or the
    compilation fails.  A cache entry that fails verification or loading is deleted and
    rebuilt, with a warning naming the file and the problem (module docstring).
    """
    if find_compiler() is None:
        warnings.warn("no C compiler found; using the uncompiled CasADi Function", stacklevel=2)
        return function
    name = function.name()
    code = generate_code([function], name)
    try:
        return compile_library(code, name, lambda lib: ca.external(name, lib), cache_dir,
                               flags_for(code) if flags is None else tuple(flags))
    except RuntimeError as error:
        warnings.warn(f"{error}; using the uncompiled CasADi Function", stacklevel=2)
        return function
