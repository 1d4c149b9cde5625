"""On-disk store of a cohort batch: one folder, one JSON per fit, one results table.

Layout of an output folder ``DIR``::

    DIR/config.json                          batch configuration (see :meth:`CohortStore.write_config`)
    DIR/fits/<subject_id>__<variant>.json    one fit: FitResult.to_dict() + "subject", "model_variant",
                                             "fit_options", "batch"
    DIR/results.csv                          one row per (subject, variant), rebuilt from the JSONs
    DIR/log.jsonl                            one line per finished fit: {"run", "subject_id",
                                             "model", "status", "wall_s", "finished"}
    DIR/cohort.lock                          the writer's lock (:class:`StoreLock`): one batch writes
                                             a folder at a time

Every file is written atomically (a temporary file in the same folder, then :func:`os.replace`), so an
interrupted batch leaves only complete files.  JSON is strict: NaN and infinities are written as
``null`` (:mod:`slipfit.models.jsonio`).

Columns of ``results.csv`` (:func:`fit_row`): ``subject_id``, ``model`` (the variant name), ``status``
(:data:`STATUSES`: solved, infeasible, not_converged, failed_verification, failed (stores written
before a fit reported its best start's SPEC status), timeout, error), ``reason``, ``wall_s`` (s, the whole fit), ``fit_objective``,
``n_starts``, ``n_solved``, ``quality_warnings`` (the codes of a solved fit's quality warnings,
comma-separated: :mod:`slipfit.fits.fitting.quality`), ``input_warnings`` (the codes of the
subject's input warnings, e.g. ``stride_speed_unusual``: :mod:`slipfit.models.plausibility`); ``param.<name>.<leg>`` (non-dimensional: k~ = k l0/(m g), angles in rad,
lengths per l0, speeds per sqrt(g l0)) and ``param_si.<name>.<leg>`` (units in
:data:`PARAM_SI_UNITS`), ``param.apex_speed`` / ``param_si.apex_speed`` (m/s);
``speed_model_mps`` (walking speed of the fitted gait), ``speed_table_mps`` (the subject's
``speed_mps``), ``apex_speed_table_mps`` (Table 4.1, stroke subjects); ``err.<output>.<leg>``
(|relative error| in %, SPEC section 7); ``err_sim_sum_pct`` (the sum of the six spatio-temporal
errors); ``sym.<output>.model|data|ratio`` (MP/LP symmetry ratios, Table 4.7).

Reading a store: :func:`load_store` gives every fit as a :class:`StoredFit` (its JSON joined with
its ``results.csv`` row; :meth:`StoredFit.gait` re-simulates it with :func:`resimulate`), or
raises :class:`StoreError` for a store that cannot be read.  Every fit JSON is checked when it is
read (:func:`check_fit_doc`): a truncated, corrupt or foreign file is reported as
``"unreadable"`` (:class:`~slipfit.models.status.Status`) with the reason, refitted by a rerun, and never counted as solved, whatever
``results.csv`` says.

One writer per folder: :meth:`CohortStore.lock` holds an exclusive lock on ``DIR/cohort.lock``
(``fcntl.flock``: the kernel drops it when its process ends, however it ends); the file says who
holds it (pid, host, start), so a second batch into the same folder is refused with a
:class:`StoreLocked` error naming the first, and a lock file left by a process that is gone (by
pid and host) is taken over with a note.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import os
import re
import socket
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import pandas as pd

from slipfit.models.case import ApexState
from slipfit.models.jsonio import write_atomic, write_json
from slipfit.models.params import PARAM_SPECS, ModelConfig, Params
from slipfit.models.simulate import Gait
from slipfit.models.status import FINAL_FIT_STATUSES, FIT_STATUSES, Status
from slipfit.models.units import SI_UNITS

from ..fitting.quality import quality_warnings, resimulate

#: Statuses a stored fit can have (:class:`slipfit.models.status.Status`); FINAL ones are skipped
#: by a rerun, the others are refit.
STATUSES = tuple(str(s) for s in FIT_STATUSES)
FINAL_STATUSES = tuple(str(s) for s in FINAL_FIT_STATUSES)

#: SI unit of each fitted parameter's ``param_si.*`` column (from its ParamSpec's unit kind).
PARAM_SI_UNITS = {**{name: spec.si_unit for name, spec in PARAM_SPECS.items()},
                  "apex_speed": SI_UNITS["speed"]}

FRONT_COLUMNS = ("subject_id", "model", "status", "reason", "wall_s", "fit_objective", "n_starts",
                 "n_solved", "speed_model_mps", "speed_table_mps", "apex_speed_table_mps",
                 "err_sim_sum_pct", "quality_warnings", "input_warnings")

_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")


def doc_input_warnings(doc: Mapping[str, Any]) -> list[dict[str, str]]:
    """A stored fit's input warnings: as the fit stored them, else (a timeout or an error, whose
    document only holds the subject) judged now from its stored subject; [] without either."""
    if "input_warnings" in doc:
        return list(doc["input_warnings"] or [])
    from ..subjects.subject import Subject

    raw = doc.get("subject")
    if not isinstance(raw, Mapping):
        return []
    try:
        return list(Subject.from_dict(raw).warnings)
    except ValueError:  # an invalid stored subject: the store's notes say so elsewhere
        return []


def safe_name(text: str) -> str:
    """``text`` with every run of characters outside ``[A-Za-z0-9_.-]`` replaced by ``_``."""
    out = _SAFE.sub("_", str(text)).strip(".")
    return out or "_"


def now_iso() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()


# ---------------------------------------------------------------------- atomic writes
def write_json_atomic(path: str | Path, obj: Any) -> None:
    """Write ``obj`` as strict JSON (NaN/inf as null, NumPy values as Python ones), atomically."""

    write_atomic(path, lambda tmp: write_json(tmp, obj))


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    write_atomic(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def read_json_strict(path: str | Path) -> Any:
    """Read a JSON file, refusing NaN/Infinity (raises ValueError)."""
    def bad(token: str) -> Any:
        raise ValueError(f"{path}: non-strict JSON constant {token}")

    return json.loads(Path(path).read_text(encoding="utf-8"), parse_constant=bad)


# ---------------------------------------------------------------------- one row per fit
def _finite_or_none(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v) if math.isfinite(float(v)) else None


def _param_columns(doc: Mapping[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {}
    si = doc.get("params_si") or {}
    nd = doc.get("params") or {}
    for name, entry in si.items():
        if name == "apex_speed":
            continue
        if name == "k_nl" and not any(v for leg, v in entry.items() if leg != "unit"):
            continue  # the linear spring: k_nl = 0 is not a fitted parameter
        for leg, v in entry.items():
            if leg == "unit":
                continue
            raw = nd.get(name)
            row[f"param.{name}.{leg}"] = _finite_or_none(raw.get(leg) if isinstance(raw, Mapping) else raw)
            row[f"param_si.{name}.{leg}"] = _finite_or_none(v)
    if "apex_speed" in si:
        row["param_si.apex_speed"] = _finite_or_none(si["apex_speed"].get("value"))
        apex = doc.get("apex") or {}
        row["param.apex_speed"] = _finite_or_none(apex.get("vx"))
    return row


def fit_row(doc: Mapping[str, Any]) -> dict[str, Any]:
    """The ``results.csv`` row of one stored fit document (see the module docstring)."""
    subject = doc.get("subject") or {}
    prov = subject.get("provenance") or {}
    batch = doc.get("batch") or {}
    stats = doc.get("fit_solver") or {}
    out_si = doc.get("outputs_si") or {}
    row: dict[str, Any] = {
        "subject_id": doc.get("subject_id", subject.get("id")),
        "model": doc.get("model_variant"),
        "status": doc.get("status"),
        "reason": doc.get("message"),
        "wall_s": _finite_or_none(batch.get("wall_s")),
        "fit_objective": _finite_or_none(doc.get("fit_objective")),
        "n_starts": stats.get("n_starts"),
        "n_solved": stats.get("n_solved"),
        "speed_model_mps": _finite_or_none(out_si.get("speed")),
        "speed_table_mps": _finite_or_none(subject.get("speed_mps")),
        "apex_speed_table_mps": _finite_or_none(prov.get("apex_speed_mps_table_4_1")),
        "err_sim_sum_pct": _finite_or_none((doc.get("err_sim") or {}).get("sum_pct")),
        "quality_warnings": ",".join(w.get("code", "?") for w in doc.get("quality_warnings") or []),
        "input_warnings": ",".join(w.get("code", "?") for w in doc_input_warnings(doc)),
    }
    row.update(_param_columns(doc))
    for name, entry in (doc.get("errors_pct") or {}).items():
        if isinstance(entry, Mapping):
            for leg, v in entry.items():
                row[f"err.{name}.{leg}"] = _finite_or_none(v)
        else:
            row[f"err.{name}"] = _finite_or_none(entry)
    for name, entry in (doc.get("symmetry") or {}).items():
        for part in ("model", "data", "ratio"):
            row[f"sym.{name}.{part}"] = _finite_or_none(entry.get(part))
    return row


def results_frame(rows: Iterable[Mapping[str, Any]], subject_order: Sequence[str] = (),
                  model_order: Sequence[str] = ()) -> pd.DataFrame:
    """Rows as a DataFrame: front columns first, the others sorted; rows ordered by subject then
    model (given orders first, the rest alphabetically)."""
    rows = list(rows)
    cols = list(FRONT_COLUMNS)
    extra = sorted({k for r in rows for k in r} - set(cols))
    df = pd.DataFrame(rows, columns=cols + extra)
    if df.empty:
        return df
    s_rank = {s: i for i, s in enumerate(subject_order)}
    m_rank = {m: i for i, m in enumerate(model_order)}
    key = [(s_rank.get(s, len(s_rank)), str(s), m_rank.get(m, len(m_rank)), str(m))
           for s, m in zip(df.subject_id, df.model)]
    order = sorted(range(len(key)), key=lambda i: key[i])
    return df.iloc[order].reset_index(drop=True)


# ---------------------------------------------------------------------- the store
class CohortStore:
    """The output folder of a cohort batch (see the module docstring).

    Parameters
    ----------
    root : path
        The folder; created (with ``fits/``) on first write.
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.fits_dir = self.root / "fits"
        self.config_path = self.root / "config.json"
        self.results_path = self.root / "results.csv"
        self.log_path = self.root / "log.jsonl"
        #: Stored fit files found unreadable or invalid while reading: {file name: why}.
        self.problems: dict[str, str] = {}

    # -- paths
    def fit_path(self, subject_id: str, model: str) -> Path:
        """``DIR/fits/<subject_id>__<model>.json`` (characters unsafe in a file name become ``_``)."""
        return self.fits_dir / f"{safe_name(subject_id)}__{safe_name(model)}.json"

    # -- config
    def read_config(self) -> dict[str, Any] | None:
        """The stored configuration, or None when there is none (or it is unreadable)."""
        try:
            return read_json_strict(self.config_path)
        except (OSError, ValueError):
            return None

    def write_config(self, config: Mapping[str, Any]) -> None:
        """Write ``config.json`` atomically."""
        write_json_atomic(self.config_path, dict(config))

    # -- lock
    def lock(self) -> "StoreLock":
        """The folder's writer lock (a context manager; :class:`StoreLocked` if another process
        holds it)."""
        return StoreLock(self.root)

    # -- fits
    def read_fit(self, subject_id: str, model: str) -> dict[str, Any] | None:
        """A stored fit document, or None when absent, unreadable or invalid
        (:func:`check_fit_doc`; a refit then replaces it, and :attr:`problems` says why)."""
        path = self.fit_path(subject_id, model)
        if not path.exists():
            return None
        doc, why = read_fit_json(path)
        if why is not None:
            self.problems[path.name] = why
            return None
        return doc

    def write_fit(self, doc: Mapping[str, Any]) -> Path:
        """Store one fit document (needs ``subject_id`` and ``model_variant``); returns its path."""
        path = self.fit_path(doc["subject_id"], doc["model_variant"])
        write_json_atomic(path, dict(doc))
        return path

    def final_fit(self, subject_id: str, model: str, fit_options: Mapping[str, Any] | None = None,
                  subject: Mapping[str, Any] | None = None) -> dict[str, Any] | None:
        """The stored final fit of (subject, model), made with these fit options and of this
        subject's data (``Subject.to_dict()``) if given, or None (an edited subject is refitted)."""
        doc = self.read_fit(subject_id, model)
        if doc is None or doc.get("status") not in FINAL_STATUSES:
            return None
        if fit_options is not None and _normal(doc.get("fit_options")) != _normal(fit_options):
            return None
        if subject is not None and _normal(doc.get("subject")) != _normal(subject):
            return None
        return doc

    def is_done(self, subject_id: str, model: str, fit_options: Mapping[str, Any] | None = None,
                subject: Mapping[str, Any] | None = None) -> bool:
        """Whether a final fit of (subject, model) is stored, with these fit options and this
        subject's data if given."""
        return self.final_fit(subject_id, model, fit_options, subject) is not None

    def fits(self) -> list[dict[str, Any]]:
        """Every readable stored fit document (file name order)."""
        if not self.fits_dir.is_dir():
            return []
        out = []
        for p in sorted(self.fits_dir.glob("*.json")):
            doc, why = read_fit_json(p)
            if why is not None:
                self.problems[p.name] = why
                continue
            out.append(doc)
        return out

    # -- results table
    def write_results(self, rows: Iterable[Mapping[str, Any]] | None = None, subject_order: Sequence[str] = (),
                      model_order: Sequence[str] = ()) -> pd.DataFrame:
        """Write ``results.csv`` (atomically) from ``rows`` (:func:`fit_row` dicts), by default
        rebuilt from every stored fit; returns the table."""
        if rows is None:
            rows = [fit_row(d) for d in self.fits()]
        df = results_frame(rows, subject_order, model_order)
        write_text_atomic(self.results_path, df.to_csv(index=False))
        return df

    def read_results(self) -> pd.DataFrame:
        """``results.csv`` as a DataFrame (subject ids as text)."""
        return pd.read_csv(self.results_path, dtype={"subject_id": str, "model": str, "status": str,
                                                     "reason": str})

    # -- log
    def append_log(self, entry: Mapping[str, Any]) -> None:
        """Append one line to ``log.jsonl`` (flushed and synced)."""
        self.root.mkdir(parents=True, exist_ok=True)
        with open(self.log_path, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(dict(entry), allow_nan=False) + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def read_log(self) -> list[dict[str, Any]]:
        """The log's entries (a torn last line, from a kill mid-write, is skipped)."""
        if not self.log_path.is_file():
            return []
        out = []
        for line in self.log_path.read_text(encoding="utf-8").splitlines():
            try:
                out.append(json.loads(line))
            except ValueError:
                continue
        return out


def _normal(obj: Any) -> str:
    """Canonical JSON text (sorted keys, tuples as lists, keys as text, NaN as NaN) for comparing
    options and subject data."""
    return json.dumps(obj, sort_keys=True, default=str)


# ---------------------------------------------------------------------- reading a store
class StoreError(ValueError):
    """The store directory is missing, has no fits, or lacks a requested subject; or another
    batch is writing it (:class:`StoreLocked`)."""


class StoreLocked(StoreError):
    """Another process holds the store's writer lock (the message names it)."""


LOCK_NAME = "cohort.lock"


def _process_start(pid: int) -> str | None:
    """The start time of process ``pid`` in clock ticks since boot (Linux /proc), or None."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[19]


def _alive(pid: int, start: str | None) -> bool:
    """Whether process ``pid`` runs on this host (and is the one that started at ``start``)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    now = _process_start(pid)
    return start is None or now is None or now == start


class StoreLock:
    """Exclusive writer lock of a store folder, ``DIR/cohort.lock`` (a context manager).

    The lock is an ``fcntl.flock`` on the file, which the kernel drops when the holding process
    ends (also when it is killed); the file's content ({pid, host, process start, started,
    command}) names the holder in the :class:`StoreLocked` error of a second writer.  A lock file
    whose holder is gone (same host: pid not running, or running but started at another time,
    i.e. a reused pid) is taken over; :attr:`note` says so.
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.path = self.root / LOCK_NAME
        self._fd: int | None = None
        self.note: str | None = None

    def holder(self) -> dict[str, Any] | None:
        """The content of the lock file (who holds or held it), or None."""
        try:
            data = json.loads(self.path.read_text(encoding="utf-8") or "null")
        except (OSError, ValueError):
            return None
        return data if isinstance(data, dict) else None

    def _describe(self, h: dict[str, Any] | None) -> str:
        if not h:
            return "another process"
        return (f"pid {h.get('pid')} on host {h.get('host')} (started {h.get('started')}: "
                f"{h.get('command') or 'slipfit cohort'})")

    def acquire(self) -> "StoreLock":
        import fcntl

        self.root.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            h = self.holder()
            raise StoreLocked(f"{self.root}: another slipfit cohort is writing this folder: "
                              f"{self._describe(h)}; wait for it to finish, or give another "
                              f"--out") from None
        except OSError:
            os.close(fd)
            raise
        old = self.holder()
        if old and old.get("pid") is not None:
            same_host = old.get("host") == socket.gethostname()
            gone = same_host and not _alive(int(old["pid"]), old.get("process_start"))
            self.note = (f"took over the lock file of {self._describe(old)}: "
                         + ("that process is no longer running" if gone else
                            "it holds no lock (the process ended)"))
        me = {"pid": os.getpid(), "host": socket.gethostname(),
              "process_start": _process_start(os.getpid()), "started": now_iso(),
              "command": " ".join(["slipfit", *sys.argv[1:]]) if sys.argv else None}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(me) + "\n").encode(), 0)
        os.fsync(fd)
        self._fd = fd
        return self

    def release(self) -> None:
        """Drop the lock and empty the file (it stays: removing it would race a waiting writer)."""
        if self._fd is None:
            return
        import fcntl

        try:
            os.ftruncate(self._fd, 0)
            fcntl.flock(self._fd, fcntl.LOCK_UN)
        finally:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> "StoreLock":
        return self.acquire()

    def __exit__(self, *exc: Any) -> None:
        self.release()


@dataclass
class StoredFit:
    """One fit of the store: its JSON (if any) and its ``results.csv`` row (if any).

    Attributes
    ----------
    subject_id, model : str
        Subject and model variant (fixed, tan, omega1, omega2, vbla, ...).
    status : str
        The fit's status (``solved``, ``failed``, ``invalid_input``, ...).
    reason : str
        Why it is not solved (``results.csv`` reason, else the fit's message); for solved fits
        the CSV reason if any, else empty.
    path : Path or None
        The fit JSON (None for a CSV row without JSON).
    data : dict or None
        The parsed JSON.
    row : dict or None
        The ``results.csv`` row.
    notes : list of str
        Problems found while reporting (unreadable JSON, a re-simulation that fell, ...).
    """

    subject_id: str
    model: str
    status: str
    reason: str
    path: Path | None = None
    data: dict[str, Any] | None = None
    row: dict[str, Any] | None = None
    notes: list[str] = field(default_factory=list)
    _gait: Gait | None = field(default=None, repr=False)
    _subject: Any = field(default=None, repr=False)
    _tried: set = field(default_factory=set, repr=False)

    @property
    def solved(self) -> bool:
        """Solved with a stored solution (parameters and apex) to re-simulate."""
        return (self.status == Status.SOLVED and self.data is not None
                and self.data.get("params") is not None and self.data.get("apex") is not None)

    @property
    def label(self) -> str:
        return f"{self.subject_id} / {self.model}"

    @property
    def message(self) -> str:
        """The fit's own message ("" without a JSON)."""
        return _text((self.data or {}).get("message"))

    def subject(self):
        """The stored :class:`~slipfit.fits.subjects.subject.Subject`, or None."""
        from ..subjects.subject import Subject

        if "subject" in self._tried:
            return self._subject
        self._tried.add("subject")
        raw = (self.data or {}).get("subject")
        if raw:
            try:
                self._subject = Subject.from_dict(raw)
            except ValueError as exc:
                self.notes.append(f"stored subject is invalid: {exc}")
        return self._subject

    def quality_warnings(self) -> list[dict[str, str]]:
        """The fit's quality warnings (:mod:`slipfit.fits.fitting.quality`): as stored, or, for
        a fit stored before they were, judged now from its JSON and re-simulated gait."""
        if not self.solved:
            return []
        if "quality_warnings" in self.data:
            return list(self.data["quality_warnings"] or [])
        return quality_warnings(self.data, self.gait())

    def input_warnings(self) -> list[dict[str, str]]:
        """The subject's input warnings (any status): :func:`doc_input_warnings`."""
        return doc_input_warnings(self.data or {})

    def gait(self) -> Gait | None:
        """The re-simulated gait (cached); None (with a note) if it cannot be simulated."""
        if "gait" not in self._tried and self.solved:
            self._tried.add("gait")
            try:
                g = resimulate(self.data)
            except (ValueError, RuntimeError) as exc:
                self.notes.append(f"re-simulation impossible: {exc}")
                return None
            if not g.ok:
                self.notes.append(f"re-simulation {g.status}")
                return None
            self._gait = g
        return self._gait


def _text(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return str(v)


def _split_name(stem: str) -> tuple[str, str]:
    sid, sep, model = stem.rpartition("__")
    return (sid, model) if sep else (stem, "")


def read_results_csv(directory: str | Path) -> pd.DataFrame | None:
    """``DIR/results.csv`` (:meth:`CohortStore.read_results`), or None if absent."""
    store = CohortStore(directory)
    return store.read_results() if store.results_path.is_file() else None


def read_json_object(path: Path) -> tuple[dict[str, Any] | None, str | None]:
    """``(the JSON object, None)`` of a stored file, or ``(None, why it cannot be read)``."""
    try:
        data = read_json_strict(path)
    except (OSError, ValueError) as exc:  # json.JSONDecodeError is a ValueError
        return None, f"cannot read {path.name}: {' '.join(str(exc).split())}"
    if not isinstance(data, dict):
        return None, f"{path.name} is not a JSON object"
    return data, None


def read_fit_json(path: Path) -> tuple[dict[str, Any] | None, str | None]:
    """``(the fit document, None)`` of a stored file, or ``(None, why it cannot be used)``: not
    readable, not JSON (e.g. truncated), or not a valid fit document (:func:`check_fit_doc`)."""
    try:
        data = read_json_strict(path)
    except (OSError, ValueError) as exc:  # json.JSONDecodeError is a ValueError
        return None, f"cannot read {path.name}: {' '.join(str(exc).split())}"
    why = check_fit_doc(data)
    if why is not None:
        return None, f"{path.name} is not a valid fit: {why}"
    return data, None


#: Fields every stored fit document has (``FitResult.to_dict()`` plus the batch's own).
FIT_DOC_FIELDS = ("status", "message", "subject_id", "model_variant")


def check_fit_doc(doc: Any) -> str | None:
    """Why ``doc`` is not a stored fit document, or None if it is one.

    Checked: a JSON object with :data:`FIT_DOC_FIELDS`, a known status (:data:`STATUSES`), and
    for a solved fit a solution that can be re-simulated: ``model``, ``params`` and ``apex``
    that parse (:class:`ModelConfig`, :class:`Params`, :class:`ApexState`) and ``outputs``."""
    if not isinstance(doc, dict):
        return f"not a JSON object (a {type(doc).__name__})"
    missing = [k for k in FIT_DOC_FIELDS if k not in doc]
    if missing:
        return f"field(s) {missing} missing"
    if doc["status"] not in STATUSES:
        return f"status {doc['status']!r} is not one of {list(STATUSES)}"
    if doc["status"] != Status.SOLVED:
        return None
    for key in ("model", "params", "apex", "outputs"):
        if not isinstance(doc.get(key), dict):
            return f"a solved fit without {key!r}"
    try:
        config = ModelConfig.from_dict(doc["model"])
        Params.from_dict(doc["params"], config.legs, symmetric=config.symmetric)
        ApexState.from_dict(doc["apex"], config.legs)
    except (ValueError, TypeError) as exc:
        return f"its solution does not parse ({exc})"
    return None


def load_store(directory: str | Path, subjects: Sequence[str] | None = None) -> list[StoredFit]:
    """Every fit of a store: the JSONs of ``DIR/fits`` joined with ``DIR/results.csv`` rows
    (rows without a JSON are kept, with their status and reason).

    Parameters
    ----------
    directory : str or Path
        The store DIR.
    subjects : sequence of str, optional
        Keep only these subject ids.

    Raises
    ------
    StoreError
        DIR is missing or not a directory, has no fits, or lacks a requested subject (the
        message names DIR).
    """
    d = Path(directory)
    if not d.is_dir():
        raise StoreError(f"store directory {str(d)!r} does not exist (or is not a directory)")
    csv = read_results_csv(d)
    rows = {} if csv is None else {(_text(r["subject_id"]), _text(r.get("model"))): r.to_dict()
                                   for _, r in csv.iterrows()}
    fits: dict[tuple[str, str], StoredFit] = {}
    for path in sorted((d / "fits").glob("*.json")) if (d / "fits").is_dir() else []:
        data, err = read_fit_json(path)
        sid, model = _split_name(path.stem)
        if data is not None:
            sid = _text((data.get("subject") or {}).get("id") or data.get("subject_id")) or sid
            model = _text(data.get("model_variant")) or model
        row = rows.pop((sid, model), None)
        # an unreadable or invalid JSON is never a solved fit, whatever results.csv says
        status = _text(data.get("status")) if data is not None else str(Status.UNREADABLE)
        reason = err or _text((row or {}).get("reason"))
        if not reason and status != Status.SOLVED:
            reason = _text((data or {}).get("message"))
        f = StoredFit(sid, model, status, reason, path, data, row)
        if err and err not in reason:
            f.notes.append(err)
        fits[(sid, model)] = f
    for (sid, model), row in rows.items():
        # a row without its JSON has no solution to show: never counted as solved
        status = _text(row.get("status")) or "unknown"
        why = "no fit JSON in the store (results.csv row only)"
        solved = status == Status.SOLVED
        fits[(sid, model)] = StoredFit(sid, model, str(Status.UNREADABLE) if solved else status,
                                       f"{why}; results.csv says {status}" if solved
                                       else _text(row.get("reason")), None, None, row, [why])
    if not fits:
        raise StoreError(f"store directory {str(d)!r} has no fits (no {d / 'fits'}/*.json and no "
                         f"rows in {d / 'results.csv'})")
    out = sorted(fits.values(), key=lambda f: (f.subject_id, f.model))
    if subjects:
        wanted = [s for item in subjects for s in str(item).split(",") if s]
        known = {f.subject_id for f in out}
        missing = [s for s in wanted if s not in known]
        if missing:
            raise StoreError(f"store directory {str(d)!r} has no fits of subject(s) {missing}; "
                             f"it has {sorted(known)}")
        out = [f for f in out if f.subject_id in wanted]
    return out
