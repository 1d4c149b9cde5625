"""Validation of the JSON inputs (CASE, SUBJECT, options) against the package's JSON Schemas.

The schemas (JSON Schema draft 2020-12) are package data, published with the package as
``slipfit/schemas/<name>.schema.json`` (:data:`SCHEMA_NAMES`); they say which fields exist,
their types and shapes and the names the registries define (laws, parameters, outputs, units).
They are generated from the registries by :mod:`slipfit.schemagen` (a test checks that the
shipped files equal the generated ones).  Ranges and physics (parameter bounds, positive masses,
plausible gaits) are checked in Python where they live (:class:`~slipfit.models.params.ParamSpec`,
:mod:`slipfit.models.plausibility`), not in the schemas.

:func:`validate` raises :class:`InputError` (a ValueError) with ONE line naming the field by its
path (``params.k.MP``, ``subject.mass_kg``, ``free[0]``) and the value given, e.g.::

    subject.mass_kg = 'abc' must be a number (got a string)
    apex = 'high' must be an object {dx, y, vx, ...} (got a string)
    CASE: unknown field 'options'; known: apex, apex_speed, energy, free, model, params, subject

A document found valid is remembered by an empty file in the cache folder's ``valid/``
(:func:`slipfit.models.diskcache.cache_subdir`), named by the SHA-256 of the schema as the live
registries make it, this module's source and the document; a new process that meets the same
document again (a second ``slipfit solve CASE.json``) does not import jsonschema (0.05-0.09 s).
Only the first :data:`MEMO_DOCUMENTS` validations of a process look there (a long run validates
many documents, cheaply once the validator is built); an invalid document is never remembered,
so it is refused every time with its one line.
"""
from __future__ import annotations

import hashlib
import json
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

#: The schemas shipped with the package (``slipfit/schemas/<name>.schema.json``).
SCHEMA_NAMES = ("case", "subject", "fit_options", "solve_options")

#: What each schema's document is called in messages about its root.
ROOT_NAMES = {"case": "CASE", "subject": "subject", "fit_options": "fit options",
              "solve_options": "solve options"}

#: How an unknown key of an options document is called ("unknown fit option 'x'").
OPTION_WORDS = {"fit_options": "fit option", "solve_options": "solve option"}

#: Extra words for a few unknown fields users are known to try.
UNKNOWN_FIELD_HINTS = {
    ("case", "options"): "solve options are keyword arguments of slipfit.solve(case, **options); "
                         "on the command line: --intervals",
}


class InputError(ValueError):
    """Invalid input: a one-line message naming the field (``path``) and the value given.

    Attributes
    ----------
    path : str
        Dotted path of the field (``params.k.MP``); ``""`` for the document itself.
    """

    def __init__(self, message: str, path: str = "") -> None:
        super().__init__(message)
        self.path = path


def schema_path(name: str):
    """The shipped schema file ``slipfit/schemas/<name>.schema.json`` (an importlib resource)."""
    if name not in SCHEMA_NAMES:
        raise KeyError(f"no schema {name!r}; known: {list(SCHEMA_NAMES)}")
    return resources.files("slipfit").joinpath("schemas", f"{name}.schema.json")


@lru_cache(maxsize=None)
def load_schema(name: str) -> dict[str, Any]:
    """The shipped schema ``name`` (parsed once per process)."""
    return json.loads(schema_path(name).read_text(encoding="utf-8"))


# ------------------------------------------------------------------ nodes of the registries
def _per_leg_number(description: str) -> dict[str, Any]:
    """A number for both legs, or ``{leg: number}``."""
    return {"description": description, "x-expected": "a number or {leg: number}",
            "anyOf": [{"type": "number"},
                      {"type": "object", "minProperties": 1,
                       "additionalProperties": {"type": "number"}}]}


def _law_data_def(data) -> dict[str, Any]:
    """A COP law's data field (:class:`~slipfit.models.laws.LawData`): one value for both legs
    or ``{leg: value}``, each of the record's own schema."""
    value = dict(data.schema) if data.schema is not None else {}
    words = value.get("x-expected", "a value")
    per_leg: dict[str, Any] = {"type": "object", "minProperties": 1,
                               "x-expected": f"{{leg: {words}}}", "additionalProperties": value}
    own = own_keys(value)
    if own:  # a per-leg object is told from one value by its keys (leg names, not the value's)
        per_leg["propertyNames"] = {"not": {"enum": own}}
    return {"description": f"{data.description} (COP law data; one for both legs or per leg)",
            "x-expected": f"{words}, or {{leg: ...}}", "anyOf": [value, per_leg]}


def registry_node(kind: str, node: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The schema node of ``kind`` made from the live registries, tagged ``x-registry``: the
    generator (:mod:`slipfit.schemagen`) writes it into the shipped files, and :func:`validate`
    refreshes it from the registries, so a law a user registers is valid input at once.

    ``kind``: ``"cop_law"``, ``"touchdown_law"`` (names and descriptions of the law records),
    ``"params"`` (every :class:`~slipfit.models.paramspec.ParamSpec` and COP law data field),
    ``"free"`` (parameter names, NAME.LEG, and the node's ``x-quantities``)."""
    from .laws import COP_LAWS, LAW_DATA, TOUCHDOWN_LAWS
    from .paramspec import PARAM_NAMES, PARAM_SPECS

    if kind in ("cop_law", "touchdown_law"):
        laws, what = (COP_LAWS, "COP law (SPEC section 4)") if kind == "cop_law" else \
            (TOUCHDOWN_LAWS, "touchdown law (SPEC section 5)")
        return {"x-registry": kind, "enum": list(laws), "description": what + ": " + "; ".join(
            f"{name}: {law.description}" for name, law in laws.items())}
    if kind == "params":
        props = {name: _per_leg_number(f"{spec.description}; non-dimensional ({spec.kind}, SI "
                                       f"unit {spec.si_unit})") for name, spec in PARAM_SPECS.items()}
        props.update({name: _law_data_def(data) for name, data in LAW_DATA.items()})
        return {"x-registry": kind, "type": ["object", "null"],
                "x-expected": "an object {name: value or {leg: value}}",
                "description": "model parameters, non-dimensional, angles in rad, and the COP "
                               "laws' data fields (SPEC sections 1, 4, 9)",
                "properties": props, "additionalProperties": False}
    if kind == "free":
        quantities = list((node or {}).get("x-quantities") or [])
        names = "|".join(sorted(PARAM_NAMES, key=len, reverse=True))
        qs = "|".join(quantities)
        return {"x-registry": kind, "x-quantities": quantities, "type": ["array", "null"],
                "x-expected": "a list of names",
                "description": "free quantities: NAME (both legs), NAME.LEG, or " + ", ".join(quantities),
                "items": {"type": "string", "pattern": f"^(({names})(\\.[^.,]+)?|{qs})$",
                          "x-expected": "a name",
                          "x-message": "free entry {value} ({path}) is not a parameter name ("
                                       + ", ".join(PARAM_NAMES) + "), NAME.LEG, or "
                                       + " or ".join(quantities)}}
    raise KeyError(f"no registry node {kind!r}")


def _live(node: Any) -> Any:
    """``node`` with every ``x-registry`` node made anew from the live registries."""
    if isinstance(node, dict):
        if "x-registry" in node:   # the registry's keys anew; the others (e.g. "type") as shipped
            fresh = registry_node(node["x-registry"], node)
            return {**node, **{k: fresh[k] for k in _REFRESHED[node["x-registry"]]}}
        return {k: _live(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_live(v) for v in node]
    return node


#: The keys of each registry node that the live registries define.
_REFRESHED = {"cop_law": ("enum", "description"), "touchdown_law": ("enum", "description"),
              "params": ("properties",), "free": ("items", "description")}


def _registry_key() -> tuple:
    """Identity of the live registries (a validator is rebuilt when a law is (un)registered)."""
    from .laws import COP_LAWS, LAW_DATA, TOUCHDOWN_LAWS
    from .paramspec import PARAM_SPECS

    return tuple(tuple((n, id(v)) for n, v in reg.items())
                 for reg in (COP_LAWS, TOUCHDOWN_LAWS, PARAM_SPECS, LAW_DATA))


def _validator(name: str):
    return _validator_for(name, _registry_key())


@lru_cache(maxsize=32)
def _validator_for(name: str, key: tuple):
    import jsonschema

    schema = _live(load_schema(name))
    cls = jsonschema.validators.validator_for(schema)
    checker = cls.TYPE_CHECKER.redefine_many({
        # the Python API takes tuples, NumPy arrays and any mapping where JSON has arrays/objects
        "array": lambda _, v: isinstance(v, (list, tuple)) or (isinstance(v, np.ndarray) and v.ndim == 1),
        "object": lambda _, v: isinstance(v, Mapping),
        "number": lambda _, v: _is_number(v),
        "integer": lambda _, v: _is_integer(v),
        "string": lambda _, v: isinstance(v, str),
    })
    return jsonschema.validators.extend(cls, type_checker=checker)(schema)


def _is_number(v: Any) -> bool:
    if isinstance(v, (bool, np.bool_)):
        return False
    return isinstance(v, (int, float, np.integer, np.floating))


def _is_integer(v: Any) -> bool:
    if isinstance(v, (bool, np.bool_)):
        return False
    if isinstance(v, (int, np.integer)):
        return True
    return isinstance(v, (float, np.floating)) and float(v).is_integer()


def validate(instance: Any, name: str, *, where: str = "") -> None:
    """Check ``instance`` against schema ``name``; raise :class:`InputError` (one line) if invalid.

    Parameters
    ----------
    instance : object
        The document (a dict as parsed from JSON, or Python values: tuples, NumPy numbers).
    name : str
        One of :data:`SCHEMA_NAMES`.
    where : str, optional
        Path of the document inside a larger one (e.g. ``"solve_options"`` inside fit options);
        prefixed to every path in the message.
    """
    plain = _plain(instance)
    memo = None
    if _MEMO_LEFT[0] > 0:
        _MEMO_LEFT[0] -= 1
        memo = _valid_marker(plain, name)
    if memo is not None and memo.is_file():
        return
    errors = list(_validator(name).iter_errors(plain))
    if errors:
        path, message = describe(min(errors, key=_order), name, where)
        raise InputError(message, path)
    if memo is not None:
        try:
            memo.parent.mkdir(parents=True, exist_ok=True)
            memo.touch()
        except OSError:  # an unwritable cache folder: validated again next time
            pass


def _str_keys(v: Any) -> bool:
    """Every mapping in ``v`` has string keys (JSON would turn other keys into strings)."""
    if isinstance(v, Mapping):
        return all(isinstance(k, str) and _str_keys(x) for k, x in v.items())
    if isinstance(v, (list, tuple)):
        return all(_str_keys(x) for x in v)
    return True


#: Subfolder of the cache folder whose empty files name the documents found valid.
VALID_KIND = "valid"
#: How many validations of a process consult (and add to) ``valid/``: a command's few input
#: documents (``slipfit solve``: the CASE and its solve options), not the many of a long run.
MEMO_DOCUMENTS = 4
_MEMO_LEFT = [MEMO_DOCUMENTS]


@lru_cache(maxsize=1)
def _source_digest() -> str:
    return hashlib.sha256(Path(__file__).read_bytes()).hexdigest()


def _valid_marker(plain: Any, name: str) -> Path | None:
    """The file that says ``plain`` was found valid against schema ``name`` (see the module
    docstring), or None: no cache folder, or a document JSON cannot hold exactly (NumPy numbers,
    NaN)."""
    from .diskcache import cache_subdir

    folder = cache_subdir(VALID_KIND)
    if folder is None or not _str_keys(plain):
        return None
    try:
        text = json.dumps([name, _source_digest(), _live(load_schema(name)), plain],
                          sort_keys=True, allow_nan=False)
    except (TypeError, ValueError):
        return None
    return folder / hashlib.sha256(text.encode("utf-8")).hexdigest()


def _plain(v: Any) -> Any:
    """``v`` with NumPy arrays as lists (so the validator walks their items)."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, Mapping):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return type(v)(_plain(x) for x in v) if isinstance(v, list) else tuple(_plain(x) for x in v)
    return v


def _order(err) -> tuple:
    # the shallowest error first (its parent is what the user got wrong), then document order
    return (len(err.absolute_path), [str(p) for p in err.absolute_path], str(err.validator))


def format_path(parts: Sequence[Any]) -> str:
    """``["params", "k", "MP"]`` -> ``params.k.MP``; list indices as ``[i]``."""
    out = ""
    for p in parts:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out


def _json_type(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, (bool, np.bool_)):
        return "a boolean"
    if _is_number(v):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, Mapping):
        return "an object"
    if isinstance(v, (list, tuple, np.ndarray)):
        return "a list"
    return f"a {type(v).__name__}"


def _short(v: Any, limit: int = 60) -> str:
    text = repr(v)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _expected(schema: Mapping[str, Any]) -> str:
    """What a schema node accepts, in words (its ``description`` first)."""
    if "x-expected" in schema:
        return schema["x-expected"]
    t = schema.get("type")
    words = {"number": "a number", "integer": "an integer", "string": "a string",
             "boolean": "true or false", "object": "an object", "array": "a list", "null": "null"}
    if isinstance(t, list):
        return " or ".join(words.get(x, x) for x in t)
    if t in words:
        return words[t]
    if "enum" in schema:
        return "one of " + ", ".join(map(str, schema["enum"]))
    return "valid"


def describe(err, name: str, where: str = "") -> tuple[str, str]:
    """``(path, one-line message)`` of a jsonschema error ``err`` in schema ``name`` (paths
    prefixed with ``where``)."""
    parts = list(err.absolute_path)
    path = _join(where, format_path(parts))
    value = err.instance
    label = path or ROOT_NAMES[name]
    kind = err.validator
    got = f"{label} = {_short(value)}"
    if kind in ("anyOf", "oneOf"):
        # the branch of the value's own type says what is wrong inside it; of several object
        # branches, the one whose fields the value uses (then the one it got furthest into)
        branches = []
        for i, branch in enumerate(err.schema[kind]):
            if _type_fits(value, branch.get("type")):
                inner = [e for e in err.context if e.schema_path and e.schema_path[0] == i]
                if inner:
                    overlap = len(set(value) & set(own_keys(branch))) if isinstance(value, Mapping) else 0
                    depth = max(len(e.absolute_path) for e in inner)
                    branches.append(((overlap, depth, -i), inner))
        if branches:
            inner = max(branches, key=lambda b: b[0])[1]
            return describe(min(inner, key=_order), name, where)
        return path, f"{got} must be {_expected(err.schema)} (got {_json_type(value)})"
    if kind == "type":
        return path, f"{got} must be {_expected(err.schema)} (got {_json_type(value)})"
    if kind == "enum":
        return path, f"{got} is not one of {', '.join(map(str, err.validator_value))}"
    if kind == "const":
        return path, f"{got} must be {err.validator_value!r}"
    if kind == "additionalProperties":
        known = sorted(err.schema.get("properties") or {})
        extra = sorted(str(k) for k in value if k not in known)
        hint = UNKNOWN_FIELD_HINTS.get((name, extra[0])) if not parts and len(extra) == 1 else None
        if not parts and not where and name in OPTION_WORDS:  # "unknown fit option 'x'"
            word = OPTION_WORDS[name]
            which = f"{word} {extra[0]!r}" if len(extra) == 1 else f"{word}s {extra!r}"
            return path, f"unknown {which}; known: {', '.join(known)}"
        which = f"field {extra[0]!r}" if len(extra) == 1 else f"fields {extra!r}"
        return path, (f"{label}: unknown {which}; known: {', '.join(known)}"
                      + (f" ({hint})" if hint else ""))
    if kind == "required":
        missing = next((r for r in err.validator_value if r not in value), "?")
        mpath = _join(where, format_path([*parts, missing]))
        desc = ((err.schema.get("properties") or {}).get(missing) or {}).get("description")
        return mpath, f"{mpath} is missing" + (f" ({desc})" if desc else "")
    if kind in ("minItems", "maxItems"):
        n = err.validator_value
        if err.schema.get("minItems") == err.schema.get("maxItems"):
            return path, f"{got} must have exactly {n} items (got {len(value)})"
        word = "at least" if kind == "minItems" else "at most"
        return path, f"{got} must have {word} {n} items (got {len(value)})"
    if kind in ("minProperties", "maxProperties"):
        word = "at least" if kind == "minProperties" else "at most"
        return path, f"{got} must have {word} {err.validator_value} entries"
    if kind == "uniqueItems":
        return path, f"{got} must not repeat an item"
    if kind == "minLength":
        return path, f"{got} must not be empty"
    if kind == "pattern":
        if "x-message" in err.schema:
            return path, err.schema["x-message"].format(path=label, value=_short(value))
        return path, f"{got} must be {_expected(err.schema)}"
    return path, f"{got}: {err.message}"


def own_keys(schema: Mapping[str, Any]) -> list[str]:
    """The property names of an object schema (its own and its anyOf/oneOf branches')."""
    keys = list(schema.get("properties") or {})
    for branch in list(schema.get("anyOf") or []) + list(schema.get("oneOf") or []):
        keys += [k for k in own_keys(branch) if k not in keys]
    return keys


def _join(where: str, path: str) -> str:
    if not where:
        return path
    if not path:
        return where
    return where + path if path.startswith("[") else f"{where}.{path}"


def _type_fits(value: Any, t: Any) -> bool:
    """Whether ``value`` has JSON type ``t`` (a name, a list of names, or None: any)."""
    if t is None:
        return True
    if isinstance(t, list):
        return any(_type_fits(value, x) for x in t)
    return {"object": lambda v: isinstance(v, Mapping),
            "array": lambda v: isinstance(v, (list, tuple)),
            "number": _is_number, "integer": _is_integer,
            "string": lambda v: isinstance(v, str),
            "boolean": lambda v: isinstance(v, (bool, np.bool_)),
            "null": lambda v: v is None}[t](value)
