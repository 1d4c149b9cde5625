"""Start-up of ``slipfit solve`` in fresh processes: cold NLP cache, warm cache, cache disabled.

Run: ``python benchmarks/bench_startup.py [repeats]`` (default 3; medians are printed).  For each
case (builtin:geyer_2006, a fixed COP; builtin:tan_3, an algebraic COP) and each repeat, with a new
empty cache folder (``SLIPFIT_CACHE_DIR``), the ``slipfit solve`` command as a subprocess: first
(the NLP is built, stored, and left to a background compile), then, once that compile is done,
second (the NLP and its compiled functions loaded: what a user's next run gets); "uncompiled" is
the second run of a cache with ``SLIPFIT_CACHE_COMPILE=0`` and "off" a run with
``SLIPFIT_CACHE_DIR=off``; the ratios second/first and second/uncompiled are the baseline
comparisons.  Then a probe process (the same solve through the Python API, timed inside) splits a
cold, a warm and a warm compiled run into: import, NLP (load or build + store), IPOPT solver
creation (``nlpsol``), initial guess (``GaitProblem._walking_start``: the atlas start, or the
apex-height scan), IPOPT, and the rest (verification by re-simulation, outputs, case parsing).
Also printed: ``import slipfit.commands.solve`` and an empty interpreter (``python -c pass``).
No assertions on time.

Measured (CasADi 3.8.2, IPOPT/MUMPS, gcc; ``bench_startup.py 3``, medians, s; wall time, CPU
time in brackets):

    With the gait atlas (the start: one simulation from the nearest stored gait), lazy
    recording and no scipy.optimize on the solve path (2026-12-22, machine otherwise idle,
    PYTHONDONTWRITEBYTECODE set):

    python -c pass 0.021; import slipfit.commands.solve 0.135 (1.6-1.7 before the lazy imports)

    case          first        second        off          second/first  off/first
    geyer_2006    0.45 (0.65)  0.42 (0.61)   0.44 (0.63)  0.95          1.00
    tan_3         0.60 (0.80)  0.55 (0.75)   0.58 (0.79)  0.91          0.97
    compiled, later runs: geyer_2006 0.36 (0.51), tan_3 0.47 (0.64); the compiling run 3.6, 5.1 s

    split (probe), s    import  nlp         nlpsol  start  ipopt  rest
    geyer_2006 warm     0.17    0.01 cache  0.05    0.04   0.02   0.06
    tan_3 warm          0.17    0.02 cache  0.08    0.12   0.03   0.07

    With the simulator's phase Functions read from the cache folder (``sim/`` entries), the
    guesses' deferred recording and the bytecode column (2026-12-22 19:05, ``bench_startup.py 5``,
    a noisier machine than above: ``python -c pass`` 0.02-0.05 s): second run geyer_2006 0.62
    (0.84), tan_3 0.86 (1.08); with bytecode cached 0.57 (0.78) and 0.62 (0.84); split of a warm
    probe: start 0.04 and 0.03 s (0.10 and 0.18 s before: the phase Functions were derived in
    every process), nlpsol 0.12 and 0.11 s, import 0.31 and 0.27 s.

    Before the atlas (the apex-height scan as the start; machine loaded): geyer_2006 second run
    0.86 s, tan_3 1.24 s; start 0.33 and 0.62 s.

    With the background compile as ``slipfit solve``'s default (2026-12-25, the second run once
    the first run's compile is done, 12 interleaved pairs against a cache with
    ``SLIPFIT_CACHE_COMPILE=0``, medians; ``python -c pass`` 0.03-0.05 s): geyer_2006 0.445 s
    against 0.555 s uncompiled, tan_3 0.52 against 0.65 s (PYTHONDONTWRITEBYTECODE set); with
    bytecode cached tan_3 0.43 against 0.565 s, geyer_2006 0.51 against 0.49 s (a noisy run:
    0.36-0.38 s when quiet; median ratio of the pairs 0.81).  The compile ended 5.0 and 7.7 s
    after the first run.  Of ``import slipfit.commands.solve`` (0.19 s), Python 3.11 building
    slipfit's 40 dataclasses is 62 ms.

(With PYTHONDONTWRITEBYTECODE=1, as in this sandbox, each run is ~0.1 s longer: slipfit's sources
are compiled in every process.)  "nlp" of a cold run includes storing the entry.  The cache turns
the NLP transcription (0.05-0.1 s) into a 0.01-0.03 s load; the IPOPT solver is still created in
every process (0.05-0.12 s: CasADi derives the Hessian and Jacobian again) unless the entry is
compiled.  "start" is the initial guess (``GaitProblem._walking_start``: the atlas start, the
scan where that fails); "rest" is mostly the re-simulation and the CASE's JSON-schema validation
(importing jsonschema: 0.04-0.09 s).
"""
from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

CASES = ("geyer_2006", "tan_3")

PROBE = textwrap.dedent("""
    import json, sys, time
    t0 = time.perf_counter()
    import slipfit.commands.solve
    from slipfit.ocp import solve as S
    from slipfit.ocp.cases import ALL_CASES
    t_import = time.perf_counter() - t0
    spent = {"nlpsol": 0.0, "start": 0.0}
    solver, walking_start = S.GaitNLP.solver, S.GaitProblem._walking_start

    def timed_solver(self, *a, **k):
        t = time.perf_counter()
        try:
            return solver(self, *a, **k)
        finally:
            spent["nlpsol"] += time.perf_counter() - t

    def timed_start(self, *a, **k):
        t = time.perf_counter()
        try:
            return walking_start(self, *a, **k)
        finally:
            spent["start"] += time.perf_counter() - t

    S.GaitNLP.solver, S.GaitProblem._walking_start = timed_solver, timed_start
    t1 = time.perf_counter()
    res = S.GaitProblem(ALL_CASES[sys.argv[1]]()).solve()
    total = time.perf_counter() - t1
    info = res.nlp.build_info
    nlp_s = info["seconds"] + info.get("save_seconds", 0.0)
    print(json.dumps({"import": t_import, "nlp": nlp_s, "source": info["source"],
                      "nlpsol": spent["nlpsol"], "start": spent["start"],
                      "ipopt": res.ipopt_wall_s, "status": str(res.status),
                      "rest": total - nlp_s - spent["nlpsol"] - spent["start"] - res.ipopt_wall_s}))
""")


def _command() -> list[str]:
    script = Path(sys.executable).with_name("slipfit")
    return [str(script)] if script.exists() else [sys.executable, "-m", "slipfit"]


def _run(argv: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall time and CPU time (user + system) of the subprocess ``argv``, s."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    out = subprocess.run(argv, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited {out.returncode}: {out.stderr.strip()[-400:]}")
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def _wall(argv: list[str], env: dict[str, str]) -> float:
    return _run(argv, env)[0]


def _wait_for_compile(folder: str, limit_s: float = 300.0) -> float:
    """Seconds until the background compile of ``folder``'s NLP cache is done (no marker left)."""
    t = time.perf_counter()
    while list(Path(folder, "nlp").glob("*.pending")) and time.perf_counter() - t < limit_s:
        time.sleep(0.05)
    return time.perf_counter() - t


def _probe(name: str, env: dict[str, str]) -> dict:
    out = subprocess.run([sys.executable, "-c", PROBE, name], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(repeats: int = 3) -> None:
    env0 = dict(os.environ)
    py = [sys.executable, "-c"]
    empty = statistics.median(_wall(py + ["pass"], env0) for _ in range(repeats))
    imp = statistics.median(
        float(subprocess.run(py + ["import time; t = time.perf_counter(); import slipfit.commands.solve; "
                                   "print(time.perf_counter() - t)"], capture_output=True, text=True,
                             check=True).stdout) for _ in range(repeats))
    print(f"python -c pass {empty:.3f} s; import slipfit.commands.solve {imp:.3f} s (in-process)")
    if os.environ.get("PYTHONDONTWRITEBYTECODE"):
        print("note: PYTHONDONTWRITEBYTECODE is set: without .pyc files every process compiles "
              "slipfit's sources again (about 0.1 s of each run)")
    print("\nwall time, s (CPU time user + system in brackets: the machine may be shared)")
    print("first: a new cache; second: the next run, once the first one's background compile is "
          "done (the default); uncompiled: the second run with SLIPFIT_CACHE_COMPILE=0; off: no "
          "cache")
    print(f"{'case':12s} {'first':>13s} {'second':>13s} {'uncompiled':>13s} {'off':>13s} "
          f"{'second/first':>13s} {'second/uncompiled':>18s}")
    splits = {}
    for name in CASES:
        runs: dict[str, list[tuple[float, float]]] = {k: [] for k in (
            "first", "second", "uncompiled", "off", "bytecode")}
        compiling = []
        env0.pop("SLIPFIT_CACHE_COMPILE", None)
        argv = _command() + ["solve", f"builtin:{name}"]
        for _ in range(repeats):
            with tempfile.TemporaryDirectory(prefix="slipfit-bench-cache-") as d:
                env = {**env0, "SLIPFIT_CACHE_DIR": d}
                runs["first"].append(_run(argv, env))
                compiling.append(_wait_for_compile(d))
                runs["second"].append(_run(argv, env))
            with tempfile.TemporaryDirectory(prefix="slipfit-bench-cache-") as d:
                env = {**env0, "SLIPFIT_CACHE_DIR": d, "SLIPFIT_CACHE_COMPILE": "0"}
                _run(argv, env)
                runs["uncompiled"].append(_run(argv, env))
            runs["off"].append(_run(argv, {**env0, "SLIPFIT_CACHE_DIR": "off"}))
        with tempfile.TemporaryDirectory(prefix="slipfit-bench-cache-") as d:
            env = {**env0, "SLIPFIT_CACHE_DIR": d}
            splits[name] = [_probe(name, env), _probe(name, env)]
        with tempfile.TemporaryDirectory(prefix="slipfit-bench-cache-") as d:
            env = {**env0, "SLIPFIT_CACHE_DIR": d, "SLIPFIT_CACHE_COMPILE": "1"}
            _probe(name, env)
            splits[name].append(_probe(name, env))
        with tempfile.TemporaryDirectory(prefix="slipfit-bench-cache-") as d, \
                tempfile.TemporaryDirectory(prefix="slipfit-bench-pyc-") as pyc:
            # Python's default: bytecode written once and read by later processes (in a
            # temporary PYTHONPYCACHEPREFIX, so the source tree is left as it is)
            env = {**env0, "SLIPFIT_CACHE_DIR": d, "PYTHONPYCACHEPREFIX": pyc}
            env.pop("PYTHONDONTWRITEBYTECODE", None)
            _run(argv, env)
            _wait_for_compile(d)
            runs["bytecode"] = [_run(argv, env) for _ in range(repeats)]
        m = {k: statistics.median(w for w, _ in v) for k, v in runs.items()}
        c = {k: statistics.median(u for _, u in v) for k, v in runs.items()}
        cols = " ".join(f"{m[k]:6.2f} ({c[k]:4.2f})" for k in ("first", "second", "uncompiled", "off"))
        print(f"{name:12s} {cols} {m['second'] / m['first']:13.2f} "
              f"{m['second'] / m['uncompiled']:18.2f}")
        print(f"{'':12s} the background compile ended {statistics.median(compiling):.1f} s after the "
              f"first run; second run with bytecode cached (Python's default): {m['bytecode']:.2f} "
              f"({c['bytecode']:.2f}), {m['bytecode'] / m['second']:.2f} of second")
    print(f"\n{'split (probe), s':19s} {'import':>6s} {'nlp':>6s} {'':6s} {'nlpsol':>6s} {'start':>5s} "
          f"{'ipopt':>6s} {'rest':>5s}  status")
    for name, (cold, warm, compiled) in splits.items():
        for label, s in (("cold", cold), ("warm", warm), ("compiled", compiled)):
            print(f"{name[:10] + ' ' + label:19s} {s['import']:6.2f} {s['nlp']:6.2f} {s['source']:6s} "
                  f"{s['nlpsol']:6.2f} {s['start']:5.2f} {s['ipopt']:6.2f} {s['rest']:5.2f}  {s['status']}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
