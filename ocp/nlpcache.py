"""A disk cache of built gait NLPs, so that a new process does not transcribe the same NLP again.

An entry is two files in the cache folder: ``nlp-<hash>.casadi`` (the NLP's CasADi Functions,
written with a ``casadi.FileSerializer``: the expression function ``nlp(x, p) -> (f, g)`` and the
evaluators of its results) and ``nlp-<hash>.json`` (its plain metadata: layout, bounds, names, the
full key and the SHA-256 of the ``.casadi`` file; no pickle).  The IPOPT solver itself is not
stored: ``casadi.nlpsol`` is created from the loaded function in every process, because a stored
solver is ten times larger on disk (its derivative functions, 6 MB for builtin:geyer_2006) and
loading it took as long as creating it (0.06 s, CasADi 3.8, measured).

The key is a stable JSON text of the NLP's structure (the model configuration, free set, mesh,
collocation, first leg, regularisation, gait quantity, registered parameter names), of the CasADi
and slipfit versions, and of a fingerprint of the source of :mod:`slipfit.models` and
:mod:`slipfit.ocp` (a changed transcription never loads an old NLP).  NLPs with an objective hook
and NLPs of laws defined outside slipfit (a user's law under a registered name could change
between processes) are never stored.

Folder: the ``nlp/`` subfolder of slipfit's cache folder (:func:`slipfit.models.diskcache.cache_root`:
``$SLIPFIT_CACHE_DIR``, else ``$XDG_CACHE_HOME/slipfit``, else ``~/.cache/slipfit``;
``SLIPFIT_CACHE_DIR=off`` disables the cache); entries are stored and read by
:mod:`slipfit.models.diskcache`.  A folder that cannot be written, or a corrupt or
incompatible entry, is never an error: the NLP is built, and :func:`cached_nlp` records why the
cache was not used (``nlp.cache_note``, which the solve adds to the result's notes).  Above
:data:`slipfit.models.diskcache.MAX_BYTES` the least recently used entries are removed when one is stored; the folder can
be deleted at any time.

Compiled entries: the C code of the functions IPOPT evaluates (CasADi's code generation) is
compiled once with the C compiler (``$CC``, ``cc`` or ``gcc``) into ``nlp-<hash>.so`` beside the
entry; later processes create the solver from the library in 1-2 ms instead of deriving it again
(0.05-0.2 s).  Compiling takes 3-9 s (``-O0``), so it is asked for (:func:`compile_mode`):
``SLIPFIT_CACHE_COMPILE=1`` compiles in the process that stores or first loads the entry;
``background`` leaves it to a detached process (``python -m slipfit.ocp.nlpcache PENDING``), so
this run does not wait and the next one finds the library; ``0`` never compiles.  Unset, the mode
is :data:`DEFAULT_COMPILE` ("off"; the ``slipfit solve`` command makes it "background", where a
new process per solve is the use).  No compiler, or a failing one, is a note, never an error.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

import casadi as ca

from slipfit.models.diskcache import CacheMiss, cache_subdir, entry_paths, load, save
from slipfit.models.diskcache import sha256 as _sha256
from slipfit.models.diskcache import source_fingerprint as _fingerprint
from slipfit.models.jsonio import write_atomic
from slipfit.models.laws import BUILTIN_COP_LAWS, BUILTIN_TOUCHDOWN_LAWS

#: Version of the entry format (part of the key).
FORMAT = 1

#: Whether and where a stored NLP's functions are compiled with the C compiler (``$CC``, else
#: ``cc``/``gcc``), once per entry: see :func:`compile_mode`.
COMPILE_VAR = "SLIPFIT_CACHE_COMPILE"

#: :data:`COMPILE_VAR`'s values, by mode.
COMPILE_VALUES = {"now": ("1", "yes", "on", "true", "now"), "background": ("background",),
                  "off": ("0", "no", "off", "false")}

#: The mode when :data:`COMPILE_VAR` is unset (:func:`set_default_compile`).
DEFAULT_COMPILE = "off"

#: A background compile whose marker is older than this (s) is taken as dead and started again.
PENDING_S = 600.0


def cache_dir() -> Path | None:
    """The NLP cache folder (see the module docstring), or None when the cache is disabled."""
    return cache_subdir("nlp")


def source_fingerprint() -> str:
    """SHA-256 of the Python source of :mod:`slipfit.models` and :mod:`slipfit.ocp` (names and
    contents), so an entry written by other code is a miss."""
    return _fingerprint("models", "ocp")


def storable(config: Any) -> bool:
    """Whether NLPs of ``config`` (a ModelConfig) may be stored: its laws are the ones slipfit
    ships (the very records: a law registered under a built-in's name is not), since the key
    names the laws, not their equations and bounds."""
    return (config.cop_law is BUILTIN_COP_LAWS.get(config.cop)
            and config.touchdown_law is BUILTIN_TOUCHDOWN_LAWS.get(config.touchdown))


def structure_key(structure: dict[str, Any]) -> dict[str, Any]:
    """The full key of an NLP ``structure`` (JSON-able values): the structure plus the format,
    the CasADi and slipfit versions and the source fingerprint."""
    # the parent package is imported with this module; read from sys.modules, not imported
    # here (the package's __init__ reaches up to slipfit.fits, above this layer)
    version = getattr(sys.modules.get("slipfit"), "__version__", "unknown")
    return {"format": FORMAT, "casadi": ca.__version__, "slipfit": version,
            "source": source_fingerprint(), **structure}


def set_default_compile(mode: str) -> None:
    """Make ``mode`` ("now", "background" or "off") this process's compile mode where
    :data:`COMPILE_VAR` is unset (the ``slipfit solve`` command: "background")."""
    global DEFAULT_COMPILE
    if mode not in COMPILE_VALUES:
        raise ValueError(f"compile mode {mode!r} is not one of {sorted(COMPILE_VALUES)}")
    DEFAULT_COMPILE = mode


def compile_mode() -> tuple[str, str | None]:
    """``(mode, note)``: "now", "background" or "off" from :data:`COMPILE_VAR` (unset:
    :data:`DEFAULT_COMPILE`); a value it does not know is "off" with a note naming it."""
    value = os.environ.get(COMPILE_VAR, "").strip().lower()
    if not value:
        return DEFAULT_COMPILE, None
    for mode, values in COMPILE_VALUES.items():
        if value in values:
            return mode, None
    return "off", (f"not compiled ({COMPILE_VAR}={os.environ[COMPILE_VAR]!r} is not 1, "
                   f"background or 0)")


def c_compiler() -> str | None:
    """The C compiler for compiled entries (``$CC``, else ``cc``, else ``gcc``), or None."""
    for name in (os.environ.get("CC", "").strip(), "cc", "gcc"):
        path = shutil.which(name) if name else None
        if path:
            return path
    return None


def _library_paths(folder: Path, key: dict[str, Any]) -> tuple[Path, Path]:
    fn_path, _ = entry_paths(folder, key)
    return fn_path.with_suffix(".so"), fn_path.with_suffix(".so.sha256")


def compiled_library(folder: Path, key: dict[str, Any]) -> Path | None:
    """The compiled library of ``key``'s entry when there is one and its checksum matches."""
    lib, digest = _library_paths(folder, key)
    try:
        if digest.read_text().strip() == _sha256(lib):
            return lib
    except OSError:
        pass
    return None


def oracle_functions(nlp_fn: ca.Function) -> list[ca.Function]:
    """The functions IPOPT evaluates for the NLP ``nlp_fn`` (inputs ``x``, ``p``; outputs ``f``,
    ``g``: the first of a stored entry's functions): the oracle itself, then the objective,
    constraints and derivatives as :func:`casadi.nlpsol` derives them (what a compiled library
    holds)."""
    x, p = nlp_fn.sx_in(0), nlp_fn.sx_in(1)
    f, g = nlp_fn(x, p)
    s = ca.nlpsol("gait", "ipopt", {"x": x, "p": p, "f": f, "g": g},
                  {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"})
    return [s.oracle()] + [s.get_function(n) for n in s.get_function()]


def compile_nlp(folder: Path, key: dict[str, Any], nlp_fn: ca.Function, cc: str) -> Path:
    """Generate the C code of the IPOPT functions of ``nlp_fn`` (:func:`oracle_functions`) and
    compile it with ``cc`` into the entry's library (``-O0``: 3-5 s for builtin:geyer_2006;
    ``-O1`` took 11 s for a solve only 20 % faster).  OSError or CalledProcessError when it
    cannot."""
    lib, digest = _library_paths(folder, key)
    with tempfile.TemporaryDirectory(prefix=".compile-", dir=folder) as tmp:
        cg = ca.CodeGenerator("nlp.c")
        for fn in oracle_functions(nlp_fn):
            cg.add(fn)
        source = cg.generate(tmp + os.sep)
        out = Path(tmp) / "nlp.so"
        subprocess.run([cc, "-fPIC", "-shared", "-O0", source, "-o", str(out)], check=True,
                       capture_output=True, timeout=600)
        os.replace(out, lib)
    write_atomic(digest, lambda t: t.write_text(_sha256(lib)))
    return lib


def _pending_path(folder: Path, key: dict[str, Any]) -> Path:
    return _library_paths(folder, key)[0].with_suffix(".so.pending")


def start_background_compile(folder: Path, key: dict[str, Any], cc: str) -> str | None:
    """Leave compiling ``key``'s entry to a detached process (``python -m slipfit.ocp.nlpcache
    PENDING``, its own session, no output), unless one is already at it (a marker file younger
    than :data:`PENDING_S` holds the key); a note when it cannot be started."""
    pending = _pending_path(folder, key)
    try:
        if pending.exists() and time.time() - pending.stat().st_mtime < PENDING_S:
            return None
        pending.unlink(missing_ok=True)
        fd = os.open(pending, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:  # another process started it just now
        return None
    except OSError as exc:
        return f"not compiled (cannot write {pending}: {exc.strerror or exc})"
    with os.fdopen(fd, "w") as fh:
        json.dump(key, fh)
    env = {**os.environ, COMPILE_VAR: "0", "CC": cc}
    try:
        subprocess.Popen([sys.executable, "-m", "slipfit.ocp.nlpcache", str(pending)], env=env,
                         stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True)
    except OSError as exc:
        pending.unlink(missing_ok=True)
        return f"not compiled (cannot start the background compile: {exc.strerror or exc})"
    return None


def compile_pending(pending: Path) -> Path:
    """Compile the entry whose key the marker ``pending`` holds (what
    :func:`start_background_compile` leaves to a new process); the marker is removed after.
    The library's path; CacheMiss, OSError or CalledProcessError when it cannot."""
    pending = Path(pending)
    try:
        key = json.loads(pending.read_text())
        cc = c_compiler()
        if cc is None:
            raise OSError("no C compiler")
        functions, _ = load(pending.parent, key)
        return compile_nlp(pending.parent, key, functions[0], cc)
    finally:
        pending.unlink(missing_ok=True)


def _use_compiled(folder: Path, key: dict[str, Any], nlp: Any, nlp_fn: ca.Function) -> str | None:
    """Attach the entry's compiled library to ``nlp`` (whose stored ``nlp`` Function is
    ``nlp_fn``, the first of its entry's functions); without one, compile it now or start a
    background compile when :func:`compile_mode` asks and a compiler is there.  A note when
    compiling failed or was not possible."""
    lib = compiled_library(folder, key)
    if lib is None:
        mode, note = compile_mode()
        cc = c_compiler() if mode != "off" else None
        if mode == "background" and cc is not None:
            return start_background_compile(folder, key, cc)
        if mode == "now" and cc is not None:
            try:
                lib = compile_nlp(folder, key, nlp_fn, cc)
            except (OSError, subprocess.SubprocessError) as exc:
                err = getattr(exc, "stderr", None) or b""
                detail = (err.decode(errors="replace").strip().splitlines() or [str(exc)])[-1]
                return f"not compiled ({type(exc).__name__}: {detail})"
        if lib is None:
            return note
    nlp.compiled = str(lib)
    nlp._solvers = {}  # a solver derived before compiling is replaced by the library's
    return None


def cached_nlp(structure: dict[str, Any] | None, build: Callable[[], Any],
               restore: Callable[[list[ca.Function], dict[str, Any]], Any]) -> Any:
    """The NLP of ``structure`` loaded from the cache folder, else ``build()`` (then stored).

    ``structure``: JSON-able description of everything the NLP depends on (None: never cached,
    e.g. an NLP with an objective hook); ``build()`` builds it, ``restore(functions, meta)``
    rebuilds it from a stored entry (``nlp.export()`` gives both).  With
    ``SLIPFIT_CACHE_COMPILE=1`` and a C compiler, the entry's IPOPT functions are also compiled
    (once) and ``nlp.compiled`` names the library.  The returned NLP has ``build_info``
    (``source``: ``"cache"`` or ``"built"``; ``seconds``; after a build ``save_seconds``, which
    includes compiling; ``compiled``) and ``cache_note``: None, or why the cache was not used
    (or the NLP not compiled).
    """
    folder = cache_dir() if structure is not None else None
    t0 = time.perf_counter()
    note = None
    if folder is not None:
        try:
            key = structure_key(structure)
            entry_paths(folder, key)
        except (TypeError, ValueError):  # a structure JSON cannot hold: never stored
            folder = None
    if folder is not None:
        try:
            functions, meta = load(folder, key)
            nlp = restore(functions, meta)
        except CacheMiss as miss:
            note = miss.note
        except (ValueError, KeyError, TypeError, IndexError) as exc:
            note = f"stored entry does not fit ({type(exc).__name__}: {exc})"
        else:
            compile_note = _use_compiled(folder, key, nlp, functions[0])
            nlp.build_info = {"source": "cache", "seconds": time.perf_counter() - t0,
                              "compiled": nlp.compiled is not None}
            nlp.cache_note = f"NLP cache: {compile_note}" if compile_note else None
            return nlp
    nlp = build()
    nlp.build_info = {"source": "built", "seconds": time.perf_counter() - t0}
    nlp.cache_note = None
    if folder is None:
        return nlp
    t1 = time.perf_counter()
    compile_note = None
    try:
        functions, meta = nlp.export()
        save(folder, key, functions, meta)
    except OSError as exc:
        where = exc.filename or folder
        note = ((note + "; ") if note else "") + f"cannot write in {where} ({exc.strerror or exc})"
    except ValueError:  # a layout JSON cannot hold: not stored, nothing wrong
        pass
    else:
        compile_note = _use_compiled(folder, key, nlp, functions[0])
    nlp.build_info.update(save_seconds=time.perf_counter() - t1, compiled=nlp.compiled is not None)
    notes = ([f"NLP cache not used ({note}): the NLP was built"] if note else []) + \
        ([f"NLP cache: {compile_note}"] if compile_note else [])
    nlp.cache_note = "; ".join(notes) or None
    return nlp


if __name__ == "__main__":  # the background compile: python -m slipfit.ocp.nlpcache PENDING
    try:
        compile_pending(Path(sys.argv[1]))
    except (CacheMiss, OSError, ValueError, subprocess.SubprocessError):
        sys.exit(1)
