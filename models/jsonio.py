"""Strict JSON for results and configurations (RFC 8259: no NaN or Infinity).

Non-finite floats become ``null``; NumPy scalars and arrays become Python numbers and lists; dict
keys become strings.  Used by every writer of the package (CLI results, fits, cohort stores)."""
from __future__ import annotations

import json
import math
import os
import uuid
from pathlib import Path
from typing import Any, Callable

import numpy as np


def jsonable(v: Any) -> Any:
    """``v`` with non-finite floats as None and NumPy types as Python types (recursively)."""
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, complex):
        return {"re": jsonable(v.real), "im": jsonable(v.imag)}
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    return v


def write_json(path: str | Path, obj: Any) -> None:
    """Write ``obj`` as indented strict JSON."""
    Path(path).write_text(json.dumps(jsonable(obj), indent=2, allow_nan=False) + "\n")


def write_atomic(path: str | Path, write: Callable[[Path], None]) -> None:
    """``write(tmp)`` to a unique temporary file beside ``path``, then rename it to ``path``
    (atomic on one file system: a reader sees the old file or the whole new one; concurrent
    writers never share a temporary file).  The temporary file is removed if ``write`` fails."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:12]}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
