"""Do the targets determine the free parameters?  (SPEC section 9 "identifiability".)

Input: the Jacobian J of the fitted outputs with respect to the free parameters, both scaled
relatively, J_ij = d(y_i / y_i) / d(p_j / p_j) = (dy_i/dp_j) p_j / y_i (see
:func:`relative_jacobian`).  Its singular value decomposition J = U S V^T says which parameter
combinations the outputs see: a right singular vector v_k with a tiny singular value
(s_k <= rel_tol * s_max, or beyond the number of outputs) is a direction the targets cannot
resolve.  A parameter is weakly determined when its share of that near-null space,
sqrt(sum_k V_jk^2) over the tiny k, reaches ``null_share_tol``, or when its own column is
negligible (relative sensitivity ||J_:j|| / max_j ||J_:j|| below ``rel_tol``).

:func:`identifiability_of` applies it to a fit: the Jacobian of the fitted outputs and curve
residuals with respect to the free quantities at the best solution, by the implicit function
theorem on the NLP's active constraints (:func:`ift_jacobian`).
"""
from __future__ import annotations

import math
import weakref
from typing import TYPE_CHECKING, Any, Sequence

import casadi as ca
import numpy as np

if TYPE_CHECKING:  # pragma: no cover - annotations only
    from .multistart import FreeVar
    from .objective import FitObjective


def relative_jacobian(jacobian, output_values: Sequence[float], param_values: Sequence[float],
                      floor: float = 1e-8) -> np.ndarray:
    """Scale an absolute Jacobian dy/dp to d(y/y)/d(p/p) = (dy_i/dp_j) p_j / y_i.

    ``floor`` replaces |y_i| or |p_j| below it (a zero parameter such as k_nl = 0 or mu = 0 has
    no relative scale; its absolute unit is then used), keeping the sign.
    """
    J = np.asarray(jacobian, dtype=float)
    y = np.asarray(output_values, dtype=float)
    p = np.asarray(param_values, dtype=float)
    if J.shape != (y.size, p.size):
        raise ValueError(f"jacobian shape {J.shape} != (n_outputs, n_params) = {(y.size, p.size)}")

    def guard(v: np.ndarray) -> np.ndarray:
        return np.where(np.abs(v) < floor, np.where(v < 0, -floor, floor), v)

    return J * guard(p)[None, :] / guard(y)[:, None]


def identifiability(jacobian, param_names: Sequence[str], output_names: Sequence[str] | None = None,
                    rel_tol: float = 1e-3, null_share_tol: float = 0.1) -> dict[str, Any]:
    """Identifiability of the free parameters from a relative Jacobian.

    Parameters
    ----------
    jacobian : array (n_outputs, n_params)
        Relatively scaled Jacobian (:func:`relative_jacobian`).
    param_names : names of the columns (e.g. "k.MP").
    output_names : names of the rows (optional, reported back).
    rel_tol : float
        A singular value s_k <= rel_tol * s_max counts as zero; a column norm below
        rel_tol * (largest column norm) counts as insensitive.
    null_share_tol : float
        A parameter whose near-null-space share reaches this is weakly determined.

    Returns
    -------
    dict with ``singular_values`` (descending, min(n_outputs, n_params) of them),
    ``condition_number`` (s_max / s_min; inf when rank-deficient or n_params > n_outputs),
    ``rank``, ``n_weak_directions``, ``params`` = {name: {"determined", "null_share",
    "sensitivity", "relative_sensitivity"}}, ``weak`` (names), ``warning`` (str, or None when
    every parameter is determined), and the tolerances used.
    """
    J = np.asarray(jacobian, dtype=float)
    if J.ndim == 1:
        J = J[:, None]
    if J.ndim != 2:
        raise ValueError(f"jacobian must be 2-D (outputs x params), got shape {J.shape}")
    m, n = J.shape
    names = list(param_names)
    if len(names) != n:
        raise ValueError(f"{len(names)} parameter names for {n} jacobian columns")
    if output_names is not None and len(output_names) != m:
        raise ValueError(f"{len(output_names)} output names for {m} jacobian rows")
    if not np.all(np.isfinite(J)):
        raise ValueError("jacobian has non-finite entries")
    if n == 0:
        raise ValueError("no free parameters")
    if not (0 < rel_tol < 1) or not (0 < null_share_tol <= 1):
        raise ValueError("rel_tol must be in (0, 1) and null_share_tol in (0, 1]")

    if m > 0:
        _, s, vt = np.linalg.svd(J, full_matrices=True)
    else:
        s, vt = np.zeros(0), np.eye(n)
    s_max = float(s[0]) if s.size else 0.0
    # singular values of all n right singular vectors (those beyond m are exactly zero)
    s_full = np.zeros(n)
    s_full[: s.size] = s
    tiny = s_full <= rel_tol * s_max if s_max > 0 else np.ones(n, dtype=bool)
    rank = int(np.sum(~tiny))
    V = vt.T  # columns are right singular vectors
    null_share = np.sqrt(np.sum(V[:, tiny] ** 2, axis=1)) if tiny.any() else np.zeros(n)
    col_norm = np.linalg.norm(J, axis=0) if m > 0 else np.zeros(n)
    max_norm = float(col_norm.max()) if n else 0.0
    rel_sens = col_norm / max_norm if max_norm > 0 else np.zeros(n)

    if rank < n or s_full[-1] == 0:
        cond = math.inf
    else:
        cond = float(s_max / s_full[-1])

    params: dict[str, dict[str, Any]] = {}
    weak = []
    reasons = []
    for j, name in enumerate(names):
        insensitive = bool(rel_sens[j] < rel_tol)
        in_null = bool(null_share[j] >= null_share_tol)
        determined = not (insensitive or in_null)
        params[name] = {"determined": determined, "null_share": float(null_share[j]),
                        "sensitivity": float(col_norm[j]), "relative_sensitivity": float(rel_sens[j])}
        if not determined:
            weak.append(name)
            why = []
            if insensitive:
                why.append(f"relative sensitivity {rel_sens[j]:.2g}")
            if in_null:
                why.append(f"near-null-space share {null_share[j]:.2f}")
            reasons.append(f"{name} ({', '.join(why)})")
    warning = None
    if weak:
        warning = ("targets weakly determine: " + "; ".join(reasons)
                   + f" [condition number {cond:.3g}, rank {rank} of {n}; fix these parameters "
                     "or add targets]")
    return {
        "singular_values": [float(v) for v in s],
        "condition_number": cond,
        "rank": rank,
        "n_params": n,
        "n_outputs": m,
        "n_weak_directions": int(np.sum(tiny)),
        "params": params,
        "weak": weak,
        "warning": warning,
        "rel_tol": rel_tol,
        "null_share_tol": null_share_tol,
        "output_names": list(output_names) if output_names is not None else None,
    }


# ---------------------------------------------------------------------- of a fit
#: Compiled IFT functions per NLP object, each NLP's dict bounded by :data:`IFT_PER_NLP`.  Weak
#: keys: an entry lives exactly as long as its NLP, so a later NLP can never get a function
#: compiled for another one (a cache keyed by ``id(nlp)`` could, once the id was reused).
_IFT_FUNCTIONS: "weakref.WeakKeyDictionary[Any, dict[tuple, ca.Function]]" = weakref.WeakKeyDictionary()
IFT_PER_NLP = 8


def _ift_function(nlp, objective: FitObjective, keys: list) -> tuple[ca.Function, tuple[int, ...]]:
    """The IFT function of ``nlp`` for these output keys and the objective's curves (compiled
    once per NLP), and the number of residual rows of each curve (in ``objective.curves`` order)."""
    per_nlp = _IFT_FUNCTIONS.setdefault(nlp, {})
    key = (tuple(keys), objective.key)
    entry = per_nlp.get(key)
    if entry is None:
        sym = nlp.symbols
        out = sym.spatiotemporal()
        y = ca.vertcat(*[out[n][l] if l is not None else out[n] for n, l in keys]) if keys else ca.SX(0, 1)
        sizes, r = [], []
        for _, s, diff, wpar in objective._curve_mismatch(sym):
            rows = objective.residual_rows(s, diff, wpar)
            sizes.append(len(rows))
            r.extend(rows)
        rv = ca.vertcat(*r) if r else ca.SX(0, 1)
        fn = ca.Function("ift", [nlp.x, nlp.p], [nlp.g, ca.jacobian(nlp.g, nlp.x), y,
                                                 ca.jacobian(y, nlp.x), rv, ca.jacobian(rv, nlp.x)])
        if len(per_nlp) >= IFT_PER_NLP:
            per_nlp.pop(next(iter(per_nlp)))
        entry = per_nlp[key] = (fn, tuple(sizes))
    return entry


def _to_sparse(m: ca.DM) -> Any:
    """A CasADi DM as a SciPy CSR matrix (its structural nonzeros only)."""
    import scipy.sparse as sp

    r, c = m.sparsity().get_triplet()
    return sp.csr_matrix((np.array(m.nonzeros(), float), (r, c)), shape=m.shape)


def sparse_lstsq(A, B: np.ndarray, rtol: float = 1e-8) -> np.ndarray:
    """Minimum-norm least-squares solution X of A X = B for a sparse A (m x n), B dense.

    A full-rank A is solved by a sparse LU of A (square), of the augmented system
    [[I, A], [A^T, 0]] (m > n: least squares) or [[I, A^T], [A, 0]] (m < n: minimum norm); the
    result is accepted when its optimality residual (A^T (A X - B), or A X - B) is below ``rtol``
    relative to B, else (a rank-deficient A) the dense SVD least squares answers, as before.
    Same answer as ``numpy.linalg.lstsq`` for full-rank A, at the cost of a sparse LU instead
    of an SVD of the (constraints x trajectory) Jacobian (7.5 s -> ~0.05 s for a stroke fit)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    m, n = A.shape
    scale = max(1.0, float(np.abs(B).max()) if B.size else 1.0)
    try:
        with np.errstate(all="raise"):
            if m == n:
                X = spla.splu(sp.csc_matrix(A)).solve(B)
                ok = np.abs(A @ X - B).max() <= rtol * scale
            elif m > n:
                K = sp.bmat([[sp.identity(m), A], [A.T, None]], format="csc")
                X = spla.splu(K).solve(np.vstack([B, np.zeros((n, B.shape[1]))]))[m:]
                ok = np.abs(A.T @ (A @ X - B)).max() <= rtol * scale * max(1.0, abs(A).max())
            else:
                K = sp.bmat([[sp.identity(n), A.T], [A, None]], format="csc")
                X = spla.splu(K).solve(np.vstack([np.zeros((n, B.shape[1])), B]))[:n]
                ok = np.abs(A @ X - B).max() <= rtol * scale
        if ok and np.isfinite(X).all():
            return np.asarray(X)
    except (RuntimeError, FloatingPointError, ValueError):
        pass  # singular: fall through to the SVD
    X, *_ = np.linalg.lstsq(A.toarray(), B, rcond=None)
    return X


def ift_jacobian(result, objective: FitObjective, free: list[FreeVar],
                 eliminate: Sequence[str] = (),
                 outputs: Sequence[tuple[str, str | None]] = ()) -> dict[str, Any]:
    """d(outputs)/d(free) of the periodic gait at a solution, by the implicit function theorem.

    The equality constraints and active inequalities g(w, theta) = 0 of the NLP define the
    trajectory w as a function of the free quantities theta; dw/dtheta = -g_w^+ g_theta
    (least squares), dy/dtheta = y_theta + y_w dw/dtheta.  Outputs: the spatio-temporal targets,
    and the weighted GRF/power residuals of the objective's curves.  ``eliminate``: labels of
    free quantities the constraints themselves fix (the apex speed of a gait whose vx
    periodicity is imposed, :func:`slipfit.fits.fitting.dof.fixed_by_periodicity`): they are
    part of w, not columns (as columns they would be held fixed while the periodicity moves
    them, and the least squares would average two incompatible responses)."""
    nlp = result.nlp
    keys = list(objective.target_keys)
    extra = [k for k in outputs]
    fn, sizes = _ift_function(nlp, objective, keys + extra)
    x = result.x
    gv = float(result.apex.vx) if nlp.gait_quantity == "apex_speed" else float(result.case.gait_value)
    p = nlp.parameter_vector(result.params, gv, objective.hook_values())
    g, Jg, y, Jy, rv, Jr = fn(x, p)
    Jg = _to_sparse(Jg)
    g, Jy, y, rv, Jr = (np.array(v.full(), float) for v in (g, Jy, y, rv, Jr))
    g, y = g.ravel(), y.ravel()
    lam_g, lam_x = result.lam_g, result.lam_x
    active = (nlp.lbg == nlp.ubg) | ((np.abs(lam_g) > 1e-9) & (
        (np.abs(g - nlp.lbg) < 1e-7) | (np.abs(g - nlp.ubg) < 1e-7)))
    theta_idx = []
    free = [f for f in free if f.label not in set(eliminate)]
    for f in free:
        if f.name == "apex_speed":
            theta_idx.append(nlp.layout.apex_vx.start)
        else:
            leg = f.leg if f.leg else nlp.free[0][1]
            theta_idx.append(nlp.layout.param(f.name, leg).start)
    # a variable is held at its bound only where it sits there (a bound multiplier alone is not
    # enough: an interior point method leaves multipliers ~ mu / distance on every bounded
    # variable, so durations and the apex state were frozen and their sensitivities lost)
    at_bound = (np.abs(lam_x) > 1e-9) & ((np.abs(x - nlp.lbx) < 1e-7) | (np.abs(x - nlp.ubx) < 1e-7))
    w_idx = [i for i in range(nlp.x.numel()) if i not in theta_idx and not at_bound[i]]
    rows = np.flatnonzero(active)
    A = Jg[rows][:, w_idx].tocsc()
    B = Jg[rows][:, theta_idx].toarray()
    dw = sparse_lstsq(A, -B)
    Jall = Jy[:, theta_idx] + Jy[:, w_idx] @ dw if keys or extra else np.zeros((0, len(theta_idx)))
    J, J_out = Jall[:len(keys)], Jall[len(keys):]
    y, y_out = y[:len(keys)], y[len(keys):]
    Jc = Jr[:, theta_idx] + Jr[:, w_idx] @ dw if Jr.shape[0] else np.zeros((0, len(theta_idx)))
    note = f"{int(active.sum())} active constraints, {len(w_idx)} trajectory unknowns"
    if active.sum() < len(w_idx):
        note += " (under-determined: minimum-norm response)"
    th = np.array([x[i] for i in theta_idx])
    return {"J": J, "y": y, "theta": th, "J_curves": Jc, "r_curves": rv.ravel(),
            "curve_sizes": sizes, "J_outputs": J_out, "y_outputs": y_out, "output_keys": extra,
            "note": note, "labels": [f.label for f in free], "eliminated": list(eliminate)}


def identifiability_of(result, objective: FitObjective, free: list[FreeVar],
                       eliminate: Sequence[str] = (), d: dict[str, Any] | None = None) -> dict[str, Any]:
    """Identifiability of the free quantities from the fit's data (targets and curves).

    Rows: relative spatio-temporal sensitivities d(y/y)/d(p/p), and the curve residuals'
    sensitivities to p/p (already scaled by the data's standard deviation and the weights).
    ``eliminate``: free quantities fixed by the constraints (see :func:`ift_jacobian`), reported
    as ``eliminated``, not as columns.  ``d``: an :func:`ift_jacobian` record of the same
    solution already computed (the fit shares one with its intervals)."""
    d = d if d is not None else ift_jacobian(result, objective, free, eliminate)
    free = [f for f in free if f.label not in set(eliminate)]
    keys = list(objective.target_keys)
    names = [f"{n}.{l}" if l else n for n, l in keys]
    Jr = relative_jacobian(d["J"], d["y"], d["theta"]) if keys else np.zeros((0, len(free)))
    Jc = d["J_curves"] * np.where(np.abs(d["theta"]) < 1e-8, 1e-8, d["theta"])[None, :]
    rows = np.vstack([Jr, Jc]) if Jc.shape[0] else Jr
    names += [f"curve[{i}]" for i in range(Jc.shape[0])]
    if rows.shape[0] == 0:
        return {"warning": "no targets: identifiability not computed", "params": {}}
    ident = identifiability(rows, [f.label for f in free], names)
    ident["method"] = ("implicit function theorem on the NLP's active constraints at the best "
                       "solution; " + d["note"])
    ident["spatiotemporal_only"] = identifiability(Jr, [f.label for f in free], names[:len(keys)]) \
        if keys else None
    if ident["spatiotemporal_only"]:
        for k in ("output_names",):
            ident["spatiotemporal_only"].pop(k, None)
    so = ident["spatiotemporal_only"]
    if so and so.get("weak"):
        extra = ("from the spatio-temporal targets alone, " + so["warning"]) if so.get("warning") else ""
        ident["warning"] = (ident["warning"] + "; " + extra) if ident["warning"] else extra
    ident["output_names"] = names[:len(keys)] + ([f"{Jc.shape[0]} curve residuals"] if Jc.shape[0] else [])
    ident["eliminated"] = {lab: "fixed by periodicity (a function of the parameters, not a "
                                "column)" for lab in eliminate}
    return ident
