"""The gait atlas: solved, verified periodic gaits over the walking range, as starting points.

A cold solve needs a forward simulation that walks over the NLP's horizon.  Searching one (the
apex-height scan of :func:`slipfit.ocp.simguess.find_walking_start`, ~25 simulations) was 75-85 %
of a cold solve.  The atlas replaces the search: it holds, per model STRUCTURE (COP law,
touchdown law, symmetric or not), the apex states of gaits that were solved and verified by
re-simulation, with their parameters.  A solve starts from the apex of the nearest atlas gait
(nearest in the law's own parameters, scaled by their fit ranges, and the gait quantity) with
the case's own parameters and gait value: one simulation instead of a scan.  Where the nearest
few gaits do not walk for these parameters, the scan remains the fallback and the result's
notes say so.

Files
-----
JSON, one per structure, ``<cop>-<touchdown>-<sym|asym>.json``::

    {"structure": {"cop", "touchdown", "symmetric", "vbla_normalised"},
     "names": [parameter names], "entries": [
        {"params": {name: [first leg, other leg]}, "apex_speed", "energy",
         "apex": {"dx", "y", "cop_progress", "cop_speed", "theta_td"},
         "walking_speed", "periodicity_residual"}, ...]}

The first leg is the apex leg of the stored gait (the case's ``apex.leg`` or first leg when
used).  The package's own files are in ``slipfit/ocp/atlas_data`` (built by
``tools/build_atlas.py`` from the built-in laws); a user's own gaits are read from
``$SLIPFIT_ATLAS_DIR`` (or the ``atlas`` folder of slipfit's cache folder,
:func:`slipfit.models.diskcache.cache_root`) and added with
:func:`add_results`.  Non-dimensional units throughout (SPEC section 1).
"""
from __future__ import annotations

import json
import math
import os
import warnings
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from slipfit.models.case import ApexState
from slipfit.models.dynamics import apex_energy
from slipfit.models.jsonio import write_atomic
from slipfit.models.params import PARAM_SPECS, ModelConfig, Params
from slipfit.models.paramspec import SPRING_PARAMS
from slipfit.models.simulate import apex_energy_vx

from slipfit.models.diskcache import OFF_VALUES, cache_root

PACKAGE_DIR = Path(__file__).with_name("atlas_data")
#: The environment variable naming the user's atlas folder (``off``: none).
ENV_VAR = "SLIPFIT_ATLAS_DIR"
#: Atlas gaits tried (nearest first) before the apex-height scan.
N_TRY = 3
#: Scale of the gait quantity in the distance (non-dimensional speed or energy).
GAIT_SCALE = 0.1


def structure_name(config: ModelConfig) -> str:
    """File stem of a structure: ``<cop>-<touchdown>-<sym|asym>`` (+ ``-raw`` for raw VBLA)."""
    raw = "" if config.vbla_normalised or config.touchdown != "vbla" else "-raw"
    return f"{config.cop}-{config.touchdown}-{'sym' if config.symmetric else 'asym'}{raw}"


def law_names(config: ModelConfig) -> tuple[str, ...]:
    """The parameters a gait of this structure depends on: spring, COP law, touchdown law."""
    return tuple(s.name for s in SPRING_PARAMS) + config.cop_law.param_names \
        + config.touchdown_law.param_names


def user_dir() -> Path | None:
    """The user's own atlas folder (may not exist): ``$SLIPFIT_ATLAS_DIR``, else the ``atlas``
    folder of slipfit's cache (:func:`slipfit.models.diskcache.cache_root`); None when turned off."""
    env = os.environ.get(ENV_VAR, "").strip()
    if env:
        return None if env.lower() in OFF_VALUES else Path(env).expanduser()
    root = cache_root()
    return None if root is None else root / "atlas"


@dataclass(frozen=True)
class AtlasGait:
    """One stored gait: per-leg parameters (first = apex leg), gait values and apex state."""

    params: dict[str, tuple[float, float]]
    apex_speed: float
    energy: float
    apex: dict[str, float]
    source: str

    def features(self, names: Sequence[str], gait_quantity: str) -> np.ndarray:
        vals = [v for n in names for v in self.params.get(n, (math.nan, math.nan))]
        return np.array(vals + [self.apex_speed if gait_quantity == "apex_speed" else self.energy])


def _read(path: Path) -> list[AtlasGait]:
    """Entries of one atlas file.  A missing file gives none; an unreadable one gives none and a
    warning naming it (the atlas only gives starting points: a solve goes on without it)."""
    if not path.exists():
        return []
    try:
        raw = json.loads(path.read_text())
        return [AtlasGait({n: (float(v[0]), float(v[1])) for n, v in e["params"].items()},
                          float(e["apex_speed"]), float(e["energy"]),
                          {k: float(v) for k, v in e["apex"].items() if v is not None}, str(path))
                for e in raw["entries"]]
    except (OSError, ValueError, KeyError, TypeError, IndexError) as exc:
        warnings.warn(f"atlas file {path} is not readable and was not used ({type(exc).__name__}: "
                      f"{exc}); solves start from the apex-height scan where it had gaits",
                      stacklevel=3)
        return []


@lru_cache(maxsize=64)
def _entries(name: str, user: str | None, stamp: float) -> tuple[AtlasGait, ...]:
    out = _read(PACKAGE_DIR / f"{name}.json")
    if user is not None:
        out += _read(Path(user) / f"{name}.json")
    return tuple(out)


def entries(config: ModelConfig) -> tuple[AtlasGait, ...]:
    """All atlas gaits of ``config``'s structure (package data + the user's folder)."""
    name = structure_name(config)
    ud = user_dir()
    f = ud / f"{name}.json" if ud is not None else None
    stamp = f.stat().st_mtime if f is not None and f.exists() else 0.0
    return _entries(name, str(ud) if ud is not None else None, stamp)


def _scales(names: Sequence[str]) -> np.ndarray:
    sc = []
    for n in names:
        lo, hi = PARAM_SPECS[n].fit_bounds
        sc += [max(hi - lo, 1e-9) * 0.1] * 2  # a tenth of the fit range is a unit of distance
    return np.array(sc + [GAIT_SCALE])


def nearest(config: ModelConfig, params: Params, leg: str, gait_quantity: str, gait_value: float,
            n: int = N_TRY) -> list[tuple[AtlasGait, float]]:
    """The ``n`` atlas gaits nearest to these parameters and gait value, with their distance.

    Stiffnesses are compared on the log scale (k~ spans 10-100 across subjects)."""
    gaits = entries(config)
    if not gaits or gait_quantity not in ("apex_speed", "energy"):
        return []
    names = law_names(config)
    other = config.other(leg)
    mine = np.array([params.get(nm, lg) for nm in names for lg in (leg, other)] + [gait_value])
    feats = np.array([g.features(names, gait_quantity) for g in gaits])
    scale = _scales(names)
    k = 2 * names.index("k")  # both legs' k~ on the log scale
    feats[:, k:k + 2] = np.log(np.maximum(feats[:, k:k + 2], 1e-9))
    mine[k:k + 2] = np.log(np.maximum(mine[k:k + 2], 1e-9))
    scale[k:k + 2] = 0.1
    d = np.sqrt(np.nansum(((feats - mine) / scale) ** 2, axis=1))
    order = np.argsort(d)[:n]
    return [(gaits[i], float(d[i])) for i in order if math.isfinite(d[i])]


def start_apex(gait: AtlasGait, config: ModelConfig, leg: str, gait_quantity: str,
               gait_value: float, params: Params) -> ApexState | None:
    """The atlas gait's apex with this case's gait value (speed, or energy at that apex)."""
    a = gait.apex
    if gait_quantity == "apex_speed":
        vx = gait_value
    else:
        try:
            vx = apex_energy_vx(config, params, leg, a["dx"], a["y"], gait_value)
        except ValueError:
            return None
    th = a.get("theta_td")
    return ApexState(leg, a["dx"], a["y"], vx, a.get("cop_progress", 0.0), a.get("cop_speed", 0.0),
                     None if th is None or not math.isfinite(th) else th)


def entry_of(result: Any) -> dict[str, Any] | None:
    """The atlas entry of a solved :class:`~slipfit.ocp.solve.GaitResult` (None if unsolved)."""
    if not getattr(result, "solved", False) or result.apex is None or result.gait is None:
        return None
    cfg, p, ap = result.case.config, result.params, result.apex
    legs = (ap.leg, cfg.other(ap.leg))
    lp = p.leg(ap.leg)
    energy = apex_energy(ap.dx, ap.y, ap.vx, lp["k"], lp["k_nl"])
    return {"params": {n: [p.get(n, lg) for lg in legs] for n in law_names(cfg)},
            "apex_speed": ap.vx, "energy": float(energy),
            "apex": {"dx": ap.dx, "y": ap.y, "cop_progress": ap.cop_progress,
                     "cop_speed": ap.cop_speed, "theta_td": ap.theta_td},
            "walking_speed": result.gait.outputs()["speed"],
            "periodicity_residual": result.periodicity_residual}


def add_results(results: Iterable[Any], directory: str | os.PathLike | None = None) -> dict[str, int]:
    """Append the solved results to the atlas files in ``directory`` (default :func:`user_dir`).

    Returns the number of gaits added per structure.  Unsolved results are skipped (an atlas
    gait is always a verified one)."""
    target = Path(directory) if directory is not None else user_dir()
    if target is None:
        raise ValueError("the atlas folder is turned off (SLIPFIT_ATLAS_DIR or SLIPFIT_CACHE_DIR "
                         "is 'off'); give a directory")
    groups: dict[str, tuple[ModelConfig, list]] = {}
    for r in results:
        e = entry_of(r)
        if e is not None:
            cfg = r.case.config
            groups.setdefault(structure_name(cfg), (cfg, []))[1].append(e)
    target.mkdir(parents=True, exist_ok=True)
    added = {}
    for name, (cfg, new) in groups.items():
        path = target / f"{name}.json"
        old = json.loads(path.read_text())["entries"] if path.exists() else []
        write_entries(path, cfg, old + new)
        added[name] = len(new)
    return added


def write_entries(path: Path, config: ModelConfig, new: list[dict[str, Any]]) -> None:
    """Write one structure's atlas file (atomically: a reader never sees half a file)."""
    doc = {"structure": {"cop": config.cop, "touchdown": config.touchdown,
                         "symmetric": config.symmetric, "vbla_normalised": config.vbla_normalised},
           "names": list(law_names(config)), "entries": new}
    write_atomic(path, lambda tmp: tmp.write_text(json.dumps(doc, separators=(",", ":"),
                                                            allow_nan=False)))
    _entries.cache_clear()
