"""What the subcommands share: exit codes, the invalid-input exception, reading JSON inputs,
checking output paths before any computation, summaries.

Exit codes: 0 success, 1 a fallen gait (or an unsuccessful solve or fit), 2 invalid input or
options (one line on stderr), 70 an internal error of slipfit (a bug: traceback and "please
report"), 130 an interrupted command.
"""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 70, 130


class InvalidInput(ValueError):
    """Bad input of a subcommand (a file, a value, an option); :func:`slipfit.cli.main` prints
    it as one line ``slipfit <command>: error: <message>`` and exits 2.  Every ValueError is
    handled the same way (the package raises ValueError for invalid input)."""


def load_json(path: str, what: str = "JSON") -> Any:
    """Read the JSON file ``path`` (a ``what``: CASE, SUBJECT, ...); raise :class:`InvalidInput`
    naming the file and what is wrong with it (missing, a folder, not UTF-8, not JSON)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except IsADirectoryError:
        raise InvalidInput(f"{path}: is a folder, not a {what} file") from None
    except FileNotFoundError:
        raise InvalidInput(f"{path}: file not found") from None
    except OSError as exc:
        raise InvalidInput(f"{path}: cannot read it ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InvalidInput(f"{path}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                           f"{exc.start}); a {what} file is JSON text") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidInput(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno}, column "
                           f"{exc.colno}); a {what} file is a JSON object") from None


def load_case(arg: str) -> dict[str, Any]:
    """The CASE of a command line argument: ``builtin:NAME`` (:data:`slipfit.ocp.cases.ALL_CASES`)
    or a CASE JSON file; :class:`InvalidInput` naming an unknown built-in or a bad file."""
    if arg.startswith("builtin:"):
        from slipfit.ocp.cases import ALL_CASES

        name = arg.split(":", 1)[1]
        if name not in ALL_CASES:
            raise InvalidInput(f"unknown built-in case {name!r}; known: {sorted(ALL_CASES)}")
        return ALL_CASES[name]()
    return load_json(arg, "CASE")


def _probe_writable(folder: Path, option: str, shown: str) -> None:
    """Create and remove a temporary file in ``folder`` (permission bits do not tell: root
    writes anywhere except on read-only file systems)."""
    try:
        fd, name = tempfile.mkstemp(prefix=".slipfit-write-check-", dir=folder)
    except OSError as exc:
        raise InvalidInput(f"{option} {shown}: cannot write in {folder} "
                           f"({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(name)


def check_output_file(path: str | os.PathLike, option: str = "--out") -> Path:
    """Check before any computation that the file ``path`` can be written: its folder exists
    and is writable, and the path is not a folder.  Raise :class:`InvalidInput` naming the
    option and the path; the file itself is not created."""
    p = Path(path)
    shown = str(path)
    if p.is_dir():
        raise InvalidInput(f"{option} {shown}: is a folder; give a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        raise InvalidInput(f"{option} {shown}: the folder {parent} does not exist")
    if not parent.is_dir():
        raise InvalidInput(f"{option} {shown}: {parent} is a file, not a folder")
    _probe_writable(parent, option, shown)
    if p.exists():
        try:
            with open(p, "ab"):
                pass
        except OSError as exc:
            raise InvalidInput(f"{option} {shown}: cannot write it ({exc.strerror or exc})") from None
    return p


def check_output_dir(path: str | os.PathLike, option: str = "--out", create: bool = True) -> Path:
    """Check before any computation that the folder ``path`` can be written; make it (not its
    parents) when ``create`` and it is missing.  Refused with :class:`InvalidInput`: a file
    where the folder should be, a missing parent, a folder that cannot be written."""
    p = Path(path)
    shown = str(path)
    if p.exists() and not p.is_dir():
        raise InvalidInput(f"{option} {shown}: is a file, not a folder")
    if not p.exists():
        parent = p.parent if str(p.parent) else Path(".")
        if not parent.is_dir():
            raise InvalidInput(f"{option} {shown}: the parent folder {parent} does not exist")
        if not create:
            raise InvalidInput(f"{option} {shown}: no such folder")
        try:
            p.mkdir()
        except FileExistsError:
            if not p.is_dir():
                raise InvalidInput(f"{option} {shown}: is a file, not a folder") from None
        except OSError as exc:
            raise InvalidInput(f"{option} {shown}: cannot make the folder "
                               f"({exc.strerror or exc})") from None
    _probe_writable(p, option, shown)
    return p


def _fmt(v: Any) -> str:
    if isinstance(v, dict):
        return "  ".join(f"{k}: {_fmt(x)}" for k, x in v.items())
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def summarise(result: dict[str, Any]) -> str:
    """Readable summary of a RESULT: status, message, warnings, outputs with units."""
    from slipfit.models.outputs import output_unit

    lines = [f"status: {result.get('status')}", f"message: {result.get('message')}"]
    for w in result.get("input_warnings") or []:
        lines.append(f"warning [{w.get('code')}]: {w.get('message')}")
    if result.get("periodicity_residual") is not None:
        lines.append(f"periodicity residual: {result['periodicity_residual']:.3g}")
    for key, si in (("outputs", False), ("outputs_si", True)):
        outs = result.get(key)
        if not outs:
            continue
        lines.append(f"{key} ({'SI' if si else 'non-dimensional'}):")
        for name, value in outs.items():
            lines.append(f"  {name:20s} {_fmt(value)}  [{output_unit(name, si)}]")
    return "\n".join(lines)
