"""Model variants of a cohort batch and the fit options they give one subject.

:data:`VARIANTS`: the fit options of each model variant (one per registered law, from the law
records);
:func:`subject_options` turns a variant into one subject's :func:`slipfit.fits.fitting.fit.fit`
options, with the subject's multistart seed :func:`subject_seed`.
"""
from __future__ import annotations

import copy
import zlib
from typing import Any, Mapping, Sequence

from slipfit.models.laws import COP_LAWS, TOUCHDOWN_LAWS
from slipfit.models.paramspec import SPRING_TEMPLATE

from ..fitting.metrics import SPATIOTEMPORAL_OUTPUTS
from ..subjects.subject import Subject

#: The thesis' six spatio-temporal targets (sec. 4.3.1): step length, single and double support.
SPATIOTEMPORAL_TARGETS = list(SPATIOTEMPORAL_OUTPUTS)
#: A variant's targets: the six and the measured touchdown angles (data, when a subject has
#: them; the walking speed enters through the fit's ``walking_speed`` option).
VARIANT_TARGETS = SPATIOTEMPORAL_TARGETS + ["theta_td"]


def law_variants() -> dict[str, dict[str, Any]]:
    """One variant per registered COP law (with the first touchdown law, a fixed angle), then one
    per other touchdown law (with the first COP law that conserves energy, the fixed pivot):
    the spring's template stiffness, the laws' ``fit_start`` values, and as free quantities k~,
    the laws' ``fit_free`` parameters and the apex speed (all from the law records)."""
    td0 = next(iter(TOUCHDOWN_LAWS.values()))
    cop0 = next(law for law in COP_LAWS.values() if law.conserves_energy)
    pairs = [(law, td0) for law in COP_LAWS.values()]
    pairs += [(cop0, td) for td in TOUCHDOWN_LAWS.values() if td is not td0]
    out: dict[str, dict[str, Any]] = {}
    for cop, td in pairs:
        name = cop.name if td is td0 else td.name
        params = {**SPRING_TEMPLATE, **dict(cop.fit_start), **dict(td.fit_start)}
        free = ["k", *cop.fit_free_names, *td.fit_free_names, "apex_speed"]
        out[name] = dict(model={"cop": cop.name, "touchdown": td.name}, params=params, free=free,
                         targets=VARIANT_TARGETS)
    return out


#: Fit options of every model variant (:func:`law_variants` of the laws registered at import).
#: Parameter names without a leg (``"k"``) are freed per leg for an asymmetric subject (``k.MP``,
#: ``k.LP``) and once for a symmetric one; ``params`` are start values (non-dimensional) that a
#: subject's own ``params`` override (e.g. the measured touchdown angles of the stroke cohort).
#: ``"defaults"``: no options of its own, the fit's defaults for each subject (the real-walking
#: defaults for a subject with GRF curves, :data:`slipfit.fits.fitting.options.REAL_WALKING_DEFAULTS`;
#: otherwise the subject's own model, params and free quantities).
FIT_DEFAULTS_VARIANT = "defaults"
VARIANTS: dict[str, dict[str, Any]] = {**law_variants(), FIT_DEFAULTS_VARIANT: {}}

#: Provenance key of a subject's start apex speed (m/s): Table 4.1 for the stroke cohort.
APEX_SPEED_KEY = "apex_speed_mps_table_4_1"

def subject_seed(subject_id: str, seed: int = 0) -> int:
    """The multistart seed of one subject: a stable 32-bit hash of (batch seed, subject id), so a
    subject's starts do not depend on which other subjects, or how many workers, a batch has."""
    return zlib.crc32(f"{int(seed)}:{subject_id}".encode("utf-8"))


def resolve_variants(models: str | Sequence[str],
                     variants: Mapping[str, Mapping[str, Any]] | None = None) -> list[str]:
    """Variant names from ``"omega2,omega1"`` or a list; ValueError naming an unknown one."""
    table = VARIANTS if variants is None else variants
    names = [m.strip() for m in models.split(",")] if isinstance(models, str) else list(models)
    names = [m for m in names if m]
    if not names:
        raise ValueError("models: no model variant given; known: " + ", ".join(table))
    for m in names:
        if m not in table:
            raise ValueError(f"models: unknown model variant {m!r}; known: {list(table)}")
    if len(set(names)) != len(names):
        raise ValueError(f"models: a variant is repeated in {names}")
    return names


def _is_symmetric(subject: Subject, spec: Mapping[str, Any]) -> bool:
    model = spec.get("model")
    if isinstance(model, Mapping) and "symmetric" in model:
        return bool(model["symmetric"])
    return bool((subject.model or {}).get("symmetric", False))


def _per_leg(free: Sequence[str], legs: Sequence[str], symmetric: bool) -> list[str]:
    out: list[str] = []
    for name in free:
        if symmetric or "." in name or name == "apex_speed":
            out.append(name)
        else:
            out.extend(f"{name}.{leg}" for leg in legs)
    return out


def subject_options(subject: Subject, variant: str, *, starts: int = 8, seed: int = 0,
                    identifiability: bool = True, solve_options: Mapping[str, Any] | None = None,
                    variants: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """The :func:`slipfit.fits.fitting.fit.fit` options of one subject and model variant.

    Parameters
    ----------
    subject : Subject
    variant : str
        A key of ``variants`` (default :data:`VARIANTS`).
    starts : int
        Multistart size.
    seed : int
        Batch seed; the subject's seed is :func:`subject_seed` (subject id, seed).
    identifiability : bool
        Compute the free parameters' identifiability (costs one Jacobian per fit).
    solve_options : dict, optional
        :class:`slipfit.ocp.solve.SolveOptions` fields, merged over the variant's.
    variants : mapping, optional
        Variant table (default :data:`VARIANTS`).

    Returns the options: the variant's ``model``; ``params`` = variant start values overridden by the
    subject's own; ``free`` per leg; ``targets`` = the variant's that the subject has; the start apex
    speed ``apex_speed_mps`` from ``subject.provenance["apex_speed_mps_table_4_1"]`` when present
    (m/s); ``starts``, ``seed``, ``identifiability`` and any other option the variant sets.
    """
    table = VARIANTS if variants is None else variants
    if variant not in table:
        raise ValueError(f"models: unknown model variant {variant!r}; known: {list(table)}")
    spec = copy.deepcopy(dict(table[variant]))
    opts: dict[str, Any] = {}
    params = dict(spec.pop("params", None) or {})
    params.update(copy.deepcopy(subject.params or {}))
    if params:
        opts["params"] = params
    if "model" in spec:
        opts["model"] = spec.pop("model")
    free = spec.pop("free", None)
    if free is not None:
        opts["free"] = _per_leg(free, subject.legs, _is_symmetric(subject, {**spec, **opts}))
    targets = spec.pop("targets", None)
    if targets is not None:
        have = [t for t in targets if t in subject.targets]
        if have:
            opts["targets"] = have
    prov = subject.provenance or {}
    if "apex_speed" not in spec and "apex_speed_mps" not in spec and prov.get(APEX_SPEED_KEY):
        opts["apex_speed_mps"] = float(prov[APEX_SPEED_KEY])
    so = dict(spec.pop("solve_options", None) or {})
    so.update(dict(solve_options or {}))
    if so:
        opts["solve_options"] = so
    opts.update(spec)
    opts["starts"] = int(starts)
    opts["seed"] = subject_seed(subject.id, seed)
    opts["identifiability"] = bool(identifiability)
    return opts
