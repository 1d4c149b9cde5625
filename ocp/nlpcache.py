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

Folder (its ``nlp/`` subfolder): ``$SLIPFIT_CACHE_DIR``, else ``$XDG_CACHE_HOME/slipfit``, else
``~/.cache/slipfit``; ``SLIPFIT_CACHE_DIR=off`` disables the cache.  A folder that cannot be written, or a corrupt or
incompatible entry, is never an error: the NLP is built, and :func:`cached_nlp` records why the
cache was not used (``nlp.cache_note``, which the solve adds to the result's notes).  Above
:data:`MAX_BYTES` the least recently used entries are removed when one is stored; the folder can
be deleted at any time.

Compiled entries (``SLIPFIT_CACHE_COMPILE=1``, opt-in): the C code of the functions IPOPT
evaluates (CasADi's code generation) is compiled once with the C compiler (``$CC``, ``cc`` or
``gcc``) into ``nlp-<hash>.so`` beside the entry; later processes create the solver from the
library in 1-2 ms instead of deriving it again (0.05-0.2 s).  Compiling takes 3-9 s (``-O0``),
which is why it is not the default; no compiler, or a failing one, is a note, never an error.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable

import casadi as ca

from slipfit.models.jsonio import write_atomic
from slipfit.models.laws import BUILTIN_COP_LAWS, BUILTIN_TOUCHDOWN_LAWS

#: Version of the entry format (part of the key).
FORMAT = 1

#: Size of the cache folder above which the least recently used entries are removed (bytes;
#: an entry of builtin:geyer_2006 on its automatic mesh is 1 MB, 3 MB with its library).
MAX_BYTES = 512 * 2**20

#: Values of ``SLIPFIT_CACHE_DIR`` that disable the cache.
OFF_VALUES = ("off", "none", "no", "false", "0")

ENV_VAR = "SLIPFIT_CACHE_DIR"

#: ``SLIPFIT_CACHE_COMPILE=1``: also compile a stored NLP's functions with the C compiler
#: (``$CC``, else ``cc``/``gcc``), once, when the entry is stored or first loaded.
COMPILE_VAR = "SLIPFIT_CACHE_COMPILE"


def cache_root() -> Path | None:
    """slipfit's cache folder (``$SLIPFIT_CACHE_DIR``, else ``$XDG_CACHE_HOME/slipfit``, else
    ``~/.cache/slipfit``), or None when disabled.  Its ``nlp/`` holds this cache, its ``atlas/``
    the user's atlas gaits (:mod:`slipfit.ocp.atlas`)."""
    env = os.environ.get(ENV_VAR, "").strip()
    if env:
        return None if env.lower() in OFF_VALUES else Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME", "").strip()
    try:
        base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    except RuntimeError:  # no home folder to be found: no cache
        return None
    return base / "slipfit"


def cache_dir() -> Path | None:
    """The NLP cache folder (see the module docstring), or None when the cache is disabled."""
    root = cache_root()
    return None if root is None else root / "nlp"


@lru_cache(maxsize=1)
def source_fingerprint() -> str:
    """SHA-256 of the Python source of :mod:`slipfit.models` and :mod:`slipfit.ocp` (names and
    contents), so an entry written by other code is a miss."""
    h = hashlib.sha256()
    here = Path(__file__).resolve().parent
    models = Path(__import__("slipfit.models", fromlist=["_"]).__file__).resolve().parent
    for folder in (models, here):
        for path in sorted(folder.glob("*.py")):
            h.update(f"{folder.name}/{path.name}\0".encode())
            h.update(path.read_bytes())
    return h.hexdigest()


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


def _key_text(key: dict[str, Any]) -> str:
    return json.dumps(key, sort_keys=True, separators=(",", ":"))


def entry_paths(folder: Path, key: dict[str, Any]) -> tuple[Path, Path]:
    """The ``.casadi`` and ``.json`` files of ``key`` in ``folder``."""
    digest = hashlib.sha256(_key_text(key).encode()).hexdigest()[:24]
    return folder / f"nlp-{digest}.casadi", folder / f"nlp-{digest}.json"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class CacheMiss(Exception):
    """No usable entry; ``note`` says why when it is worth telling (None: simply absent)."""

    def __init__(self, note: str | None = None) -> None:
        super().__init__(note or "no entry")
        self.note = note


def load(folder: Path, key: dict[str, Any]) -> tuple[list[ca.Function], dict[str, Any]]:
    """The stored Functions and metadata of ``key``; :class:`CacheMiss` when there are none or
    they are unusable (a corrupt or incompatible entry, with its reason)."""
    fn_path, meta_path = entry_paths(folder, key)
    try:
        text = meta_path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CacheMiss() from None
    except OSError as exc:
        raise CacheMiss(f"cannot read {meta_path} ({exc.strerror or exc})") from None
    try:
        doc = json.loads(text)
        stored_key, meta, digest = doc["key"], doc["meta"], doc["casadi_sha256"]
    except (ValueError, KeyError, TypeError) as exc:
        raise CacheMiss(f"{meta_path} is corrupt ({type(exc).__name__}: {exc})") from None
    if _key_text(stored_key) != _key_text(key):
        raise CacheMiss(f"{meta_path} is for another NLP structure")
    try:
        actual = _sha256(fn_path)
    except OSError as exc:
        raise CacheMiss(f"cannot read {fn_path} ({exc.strerror or exc})") from None
    if actual != digest:  # checked before CasADi reads it: a damaged file must not reach it
        raise CacheMiss(f"{fn_path} is corrupt (checksum differs from its record)")
    try:
        functions = ca.FileDeserializer(str(fn_path)).unpack()
    except Exception as exc:  # CasADi's own errors (another serialisation version...)
        raise CacheMiss(f"{fn_path} could not be read by CasADi {ca.__version__} "
                        f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None
    if not isinstance(functions, list):
        functions = [functions]
    try:
        os.utime(meta_path)  # last use, for pruning
    except OSError:
        pass
    return functions, meta


def prune(folder: Path, max_bytes: int = MAX_BYTES) -> list[str]:
    """Remove the least recently used entries (by their record's time) until the folder holds at
    most ``max_bytes``; returns the removed entries' names.  Files that vanish or cannot be
    removed (another process) are skipped."""
    entries: dict[str, list[Path]] = {}
    for p in folder.glob("nlp-*"):
        entries.setdefault(p.name.split(".", 1)[0], []).append(p)

    def stat(p: Path) -> tuple[float, int]:
        try:
            st = p.stat()
            return st.st_mtime, st.st_size
        except OSError:
            return 0.0, 0

    sized = []
    for name, files in entries.items():
        used = max((stat(p)[0] for p in files if p.suffix == ".json"), default=0.0)
        sized.append((used, name, files, sum(stat(p)[1] for p in files)))
    total = sum(e[3] for e in sized)
    removed = []
    for used, name, files, size in sorted(sized):
        if total <= max_bytes:
            break
        for p in sorted(files, key=lambda p: p.suffix != ".json"):  # the record first
            try:
                p.unlink()
            except OSError:
                pass
        total -= size
        removed.append(name)
    return removed


def save(folder: Path, key: dict[str, Any], functions: list[ca.Function], meta: dict[str, Any]) -> None:
    """Store an entry (the ``.casadi`` file first, then the ``.json`` record naming its checksum:
    a reader sees a whole entry or none).  OSError when the folder cannot be written."""
    fn_path, meta_path = entry_paths(folder, key)

    def write_functions(tmp: Path) -> None:
        s = ca.FileSerializer(str(tmp))
        s.pack(list(functions))
        del s  # closes the file

    write_atomic(fn_path, write_functions)
    doc = {"key": key, "casadi_sha256": _sha256(fn_path), "meta": meta}
    write_atomic(meta_path, lambda tmp: tmp.write_text(json.dumps(doc), encoding="utf-8"))
    prune(folder)


def c_compiler() -> str | None:
    """The C compiler for compiled entries when ``SLIPFIT_CACHE_COMPILE`` asks for them and one
    is installed (``$CC``, else ``cc``, else ``gcc``), else None."""
    if os.environ.get(COMPILE_VAR, "").strip().lower() not in ("1", "yes", "on", "true"):
        return None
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


def compile_nlp(folder: Path, key: dict[str, Any], nlp: Any, cc: str) -> Path:
    """Generate the C code of ``nlp``'s IPOPT functions and compile it with ``cc`` into the
    entry's library (``-O0``: 3-5 s for builtin:geyer_2006; ``-O1`` took 11 s for a solve only
    20 % faster).  OSError or CalledProcessError when it cannot."""
    lib, digest = _library_paths(folder, key)
    with tempfile.TemporaryDirectory(prefix=".compile-", dir=folder) as tmp:
        cg = ca.CodeGenerator("nlp.c")
        for fn in nlp.oracle_functions():
            cg.add(fn)
        source = cg.generate(tmp + os.sep)
        out = Path(tmp) / "nlp.so"
        subprocess.run([cc, "-fPIC", "-shared", "-O0", source, "-o", str(out)], check=True,
                       capture_output=True, timeout=600)
        os.replace(out, lib)
    write_atomic(digest, lambda t: t.write_text(_sha256(lib)))
    return lib


def _use_compiled(folder: Path, key: dict[str, Any], nlp: Any) -> str | None:
    """Attach the entry's compiled library to ``nlp`` (compiling it first when asked and
    possible); a note when compiling failed."""
    lib = compiled_library(folder, key)
    cc = c_compiler() if lib is None else None
    if cc is not None:
        try:
            lib = compile_nlp(folder, key, nlp, cc)
        except (OSError, subprocess.SubprocessError) as exc:
            err = getattr(exc, "stderr", None) or b""
            detail = (err.decode(errors="replace").strip().splitlines() or [str(exc)])[-1]
            return f"not compiled ({type(exc).__name__}: {detail})"
    if lib is not None:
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
            compile_note = _use_compiled(folder, key, nlp)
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
        compile_note = _use_compiled(folder, key, nlp)
    nlp.build_info.update(save_seconds=time.perf_counter() - t1, compiled=nlp.compiled is not None)
    notes = ([f"NLP cache not used ({note}): the NLP was built"] if note else []) + \
        ([f"NLP cache: {compile_note}"] if compile_note else [])
    nlp.cache_note = "; ".join(notes) or None
    return nlp
