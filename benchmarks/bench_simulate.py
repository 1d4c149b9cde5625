"""Per-stride wall time of simulate(): method="rk" (chunked CasADi RK8) vs "dop853" (scipy).

Run: ``python benchmarks/bench_simulate.py [repeats]``.  Both methods are timed in the same
process, after one warm-up call each (Function construction is cached per COP law).  Prints the
per-stride time (2 steps from an apex), the speed-up and the agreement of event times / apex
states between the two integrators.  No assertions on time.
"""
from __future__ import annotations

import sys
import time

from slipfit.models import Params
from slipfit.models.examples import simulation_starts
from slipfit.models.simulate import simulate

GAITS = simulation_starts()


def _time(cfg, par, apex, method: str, repeats: int):
    gait = simulate(cfg, par, apex, 2, method=method)  # warm-up (builds the cached Functions)
    t0 = time.perf_counter()
    for _ in range(repeats):
        gait = simulate(cfg, par, apex, 2, method=method)
    return (time.perf_counter() - t0) / repeats, gait


def main(repeats: int = 5) -> None:
    print(f"{'gait':8s} {'dop853 [ms]':>12s} {'rk [ms]':>9s} {'speed-up':>9s} {'rhs dop853':>11s} "
          f"{'max|dt_event|':>14s} {'max|d apex|':>12s}")
    for name, (cfg, p, apex) in GAITS.items():
        par = Params.from_dict(p, cfg.legs, True)
        t_ref, ref = _time(cfg, par, apex, "dop853", repeats)
        t_rk, fast = _time(cfg, par, apex, "rk", repeats)
        if ref.ok and fast.ok:
            dt = max(abs(a["t"] - b["t"]) for a, b in zip(ref.events, fast.events))
            da = max(abs(getattr(a, k) - getattr(b, k)) for a, b in zip(ref.apexes, fast.apexes)
                     for k in ("dx", "y", "vx", "cop_progress", "cop_speed"))
            acc = f"{dt:14.2e} {da:12.2e}"
        else:
            acc = f"  {ref.status[:20]} / {fast.status[:20]}"
        print(f"{name:8s} {1e3 * t_ref:12.1f} {1e3 * t_rk:9.1f} {t_ref / t_rk:8.1f}x {ref.n_rhs:11d} {acc}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
