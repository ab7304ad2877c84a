"""CasADi functions compiled to C once and cached on disk.

CasADi's virtual machine runs a function's instructions one at a time; the same
function generated as C and compiled with gcc runs several times faster. The shared
libraries live in ``$ODIN_OCP_CACHE`` (default ``~/.cache/odin_ocp``), named by a hash
of their source (or of a caller's key), the CasADi version, the compiler flags and the
CPU (``-march=native`` code only runs on the CPU kind it was built for), so a second
process reuses them without compiling. Without a C compiler, or with
``ODIN_OCP_NO_COMPILE=1``, the functions are returned as they are.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Sequence

import casadi as ca

#: Default gcc flags: fastest code; the CPU is part of the cache key.
FLAGS = ("-O3", "-march=native")


def cache_directory() -> Path:
    """Where compiled libraries are kept (``$ODIN_OCP_CACHE`` or ``~/.cache/odin_ocp``)."""
    return Path(os.environ.get("ODIN_OCP_CACHE", Path.home() / ".cache" / "odin_ocp"))


def compiling_enabled() -> bool:
    """False without gcc or with ``ODIN_OCP_NO_COMPILE`` set."""
    return not os.environ.get("ODIN_OCP_NO_COMPILE") and shutil.which("gcc") is not None


def cpu_name() -> str:
    """Machine and CPU model (part of every cache key)."""
    try:
        with open("/proc/cpuinfo") as info:
            for line in info:
                if line.startswith("model name"):
                    return platform.machine() + ":" + line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.machine() + ":" + platform.processor()


def _digest(content: bytes, flags: Sequence[str]) -> str:
    return hashlib.sha256(content + ca.__version__.encode() + " ".join(flags).encode()
                          + cpu_name().encode()).hexdigest()[:16]


def cached_library(name: str, key: str, flags: Sequence[str] = FLAGS) -> Path | None:
    """The library that :func:`compile_functions` built under ``key``, if it is on disk
    (None when compiling is disabled: ``ODIN_OCP_NO_COMPILE`` means no compiled code)."""
    if not compiling_enabled():
        return None
    library = cache_directory() / f"{name}_{_digest(key.encode(), flags)}.so"
    return library if library.exists() else None


def load(library: Path, names: Sequence[str]) -> list[ca.Function]:
    """The functions ``names`` of a compiled library."""
    return [ca.external(fname, str(library)) for fname in names]


def compile_functions(functions: Sequence[ca.Function], name: str, key: str | None = None,
                      flags: Sequence[str] = FLAGS, background_flags: Sequence[str] | None = None
                      ) -> list[ca.Function]:
    """Several functions generated into one C file, compiled, loaded back.

    Parameters
    ----------
    functions : sequence of casadi.Function
    name : str
        Library name (the file is ``<name>_<hash>.so``).
    key : str, optional
        Cache key. Default: the generated source itself. A caller that can fingerprint
        the functions more cheaply than building them (see :func:`cached_library`) passes
        that fingerprint here.
    flags : sequence of str
        gcc optimisation flags.
    background_flags : sequence of str, optional
        Also build the library with these (slower to compile, faster) flags in a
        detached low-priority gcc process, under the same key, for later processes
        (:func:`cached_library` with these flags finds it once it is there).

    Returns
    -------
    list of casadi.Function
        The compiled functions (the originals when compiling is disabled or fails).
    """
    functions = list(functions)
    if not compiling_enabled():
        return functions
    cache = cache_directory()
    try:
        cache.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=cache) as work:
            generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
            for function in functions:
                generator.add(function)
            generator.generate(str(work) + os.sep)
            source = Path(work) / f"{name}.c"
            content = key.encode() if key is not None else source.read_bytes()
            library = cache / f"{name}_{_digest(content, flags)}.so"
            if not library.exists():
                with _building(library):
                    if not library.exists():  # not built by another process while this one waited
                        built = Path(work) / library.name
                        subprocess.run(["gcc", *flags, "-fPIC", "-shared", str(source), "-o", str(built), "-lm"],
                                       check=True, capture_output=True, timeout=900)
                        os.replace(built, library)
            if background_flags is not None:
                _compile_in_background(source, name, content, background_flags)
        return load(library, [f.name() for f in functions])
    except (OSError, subprocess.SubprocessError, RuntimeError):
        return functions


@contextlib.contextmanager
def _building(library: Path):
    """Hold ``library``'s build lock (``.lock`` beside it): two processes that need the same library
    at once (two test workers, two commands) compile it once, the second waiting for the first."""
    try:
        import fcntl
    except ImportError:  # no POSIX locks: each process compiles its own, renamed into place
        yield
        return
    with open(library.with_suffix(".lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _compile_in_background(source: Path, name: str, content: bytes, flags: Sequence[str]) -> None:
    """Start a detached ``nice gcc`` that builds ``source`` into the cache with ``flags``.

    The source is copied next to the future library (``.c``): its presence marks a build
    in progress (no second one is started); the shell removes it when gcc is done and
    renames the result into place only on success.
    """
    library = cache_directory() / f"{name}_{_digest(content, flags)}.so"
    pending = library.with_suffix(".c")
    if library.exists():
        return
    try:
        # A marker older than an hour is from a build that was killed: start again.
        if time.time() - pending.stat().st_mtime < 3600:
            return
    except FileNotFoundError:
        pass
    shutil.copyfile(source, pending)
    partial = library.with_suffix(".so.part")
    command = (f"nice -n 19 gcc {' '.join(flags)} -fPIC -shared '{pending}' -o '{partial}' -lm "
               f"&& mv -f '{partial}' '{library}'; rm -f '{pending}' '{partial}'")
    subprocess.Popen(["sh", "-c", command], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                     stderr=subprocess.DEVNULL, start_new_session=True)


def compiled(function: ca.Function, flags: Sequence[str] = FLAGS) -> ca.Function:
    """``function`` compiled to C and loaded back, cached on disk by its source.

    Falls back to ``function`` itself without a C compiler (or with
    ``ODIN_OCP_NO_COMPILE=1``) or when compiling fails.
    """
    return compile_functions([function], function.name(), flags=flags)[0]


__all__ = ["compiled", "compile_functions", "cached_library", "load", "cache_directory",
           "compiling_enabled", "cpu_name", "FLAGS"]
