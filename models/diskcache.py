"""slipfit's cache folder and its entries of stored CasADi Functions (no pickle).

Built CasADi Functions are expensive to derive in every new process (the simulator's Runge-Kutta
step of an algebraic COP law: 0.1-0.15 s; a gait NLP: 0.05-0.1 s) and cheap to read back
(0.005-0.03 s).  An ENTRY of a cache subfolder ``<kind>/`` (``nlp/``: the gait NLPs of
:mod:`slipfit.ocp.nlpcache`; ``sim/``: the simulator's phase Functions of
:func:`slipfit.models.integrate.rk_functions`) is two files named by the hash of its key:

- ``<kind>-<hash>.casadi``: the Functions, written with a ``casadi.FileSerializer``;
- ``<kind>-<hash>.json``: the full key, the SHA-256 of the ``.casadi`` file and plain metadata.

A reader sees a whole entry or none (the ``.casadi`` file is written first, then the record
naming its checksum; both atomically), and a damaged ``.casadi`` file never reaches CasADi (its
checksum is compared first).  Every key holds the CasADi version and a fingerprint of the source
the Functions come from (:func:`source_fingerprint`), so changed code never loads an old entry.

Folder: ``$SLIPFIT_CACHE_DIR``, else ``$XDG_CACHE_HOME/slipfit``, else ``~/.cache/slipfit``;
``SLIPFIT_CACHE_DIR=off`` disables every cache.  Above :data:`MAX_BYTES` per subfolder the least
recently used entries are removed when one is stored; the folder can be deleted at any time.
"""
from __future__ import annotations

import hashlib
import json
import os
from functools import lru_cache
from pathlib import Path
from typing import Any

import casadi as ca

from .jsonio import write_atomic

#: Size of a cache subfolder above which the least recently used entries are removed (bytes;
#: an NLP entry of builtin:geyer_2006 on its automatic mesh is 1 MB, 3 MB with its library; the
#: simulator's Functions of one law 0.4-1 MB).
MAX_BYTES = 512 * 2**20

#: Values of ``SLIPFIT_CACHE_DIR`` that disable the cache.
OFF_VALUES = ("off", "none", "no", "false", "0")

ENV_VAR = "SLIPFIT_CACHE_DIR"


def cache_root() -> Path | None:
    """slipfit's cache folder (``$SLIPFIT_CACHE_DIR``, else ``$XDG_CACHE_HOME/slipfit``, else
    ``~/.cache/slipfit``), or None when disabled.  Its ``nlp/`` holds the NLP cache, ``sim/``
    the simulator's Functions, ``atlas/`` the user's atlas gaits (:mod:`slipfit.ocp.atlas`)."""
    env = os.environ.get(ENV_VAR, "").strip()
    if env:
        return None if env.lower() in OFF_VALUES else Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME", "").strip()
    try:
        base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    except RuntimeError:  # no home folder to be found: no cache
        return None
    return base / "slipfit"


def cache_subdir(kind: str) -> Path | None:
    """The subfolder ``kind`` of :func:`cache_root` (None when the cache is disabled)."""
    root = cache_root()
    return None if root is None else root / kind


@lru_cache(maxsize=None)
def source_fingerprint(*packages: str) -> str:
    """SHA-256 of the Python source (file names and contents) of the given slipfit subpackages
    (``"models"``, ``"ocp"``: folders beside this one's), so an entry written by other code is
    a miss."""
    h = hashlib.sha256()
    root = Path(__file__).resolve().parent.parent  # the subpackages' folders are siblings
    for name in packages:
        for path in sorted((root / name).glob("*.py")):
            h.update(f"{name}/{path.name}\0".encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def key_text(key: dict[str, Any]) -> str:
    """The stable JSON text of a key (TypeError/ValueError when it is not JSON-able)."""
    return json.dumps(key, sort_keys=True, separators=(",", ":"))


def entry_paths(folder: Path, key: dict[str, Any]) -> tuple[Path, Path]:
    """The ``.casadi`` and ``.json`` files of ``key`` in ``folder`` (named after the folder)."""
    digest = hashlib.sha256(key_text(key).encode()).hexdigest()[:24]
    return folder / f"{folder.name}-{digest}.casadi", folder / f"{folder.name}-{digest}.json"


def sha256(path: Path) -> str:
    """SHA-256 of a file's bytes (OSError when it cannot be read)."""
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
    if key_text(stored_key) != key_text(key):
        raise CacheMiss(f"{meta_path} is for another key")
    try:
        actual = sha256(fn_path)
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
    for p in folder.glob(f"{folder.name}-*"):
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
    doc = {"key": key, "casadi_sha256": sha256(fn_path), "meta": meta}
    write_atomic(meta_path, lambda tmp: tmp.write_text(json.dumps(doc), encoding="utf-8"))
    prune(folder)


def cached_functions(kind: str, key: dict[str, Any], build) -> tuple[list[ca.Function], dict[str, Any]]:
    """The Functions and metadata of ``key`` from the subfolder ``kind``, else ``build()``
    (returning ``(functions, meta)``, then stored).  Never raises for the cache itself: a disabled, unreadable,
    corrupt or unwritable cache means the Functions are built (and maybe not stored)."""
    folder = cache_subdir(kind)
    if folder is not None:
        try:
            return load(folder, key)
        except CacheMiss:
            pass
    functions, meta = build()
    if folder is not None:
        try:
            save(folder, key, functions, meta)
        except OSError:
            pass
    return functions, meta
