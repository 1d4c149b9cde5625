"""The package's process pool (slipfit.ocp.pool): results come back from the workers, and a
worker whose parent is killed without ending its pool ends itself instead of running on."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

from slipfit.ocp.pool import PARENT_POLL_S, process_map


def test_process_map_returns_every_result():
    out = sorted((k, r) for k, r, err in process_map(abs, [-3, 4, -5], workers=2) if err is None)
    assert out == [(0, 3), (1, 4), (2, 5)]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (dead, not yet reaped by its new parent) counts as gone
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def test_workers_end_when_their_parent_is_killed():
    """SIGKILL of the process that owns the pool (no handler can stop the pool): its workers,
    busy with a minute-long task, are gone within a few polls."""
    script = textwrap.dedent("""
        import os, sys, time
        from slipfit.ocp.pool import ProcessPool
        with ProcessPool(2) as pool:
            futs = [pool.submit(time.sleep, 60) for _ in range(2)]
            while len(pool._ex._processes) < 2:
                time.sleep(0.05)
            print(" ".join(str(p) for p in pool._ex._processes), flush=True)
            time.sleep(120)
    """)
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        workers = [int(p) for p in parent.stdout.readline().split()]
        assert len(workers) == 2 and all(_alive(p) for p in workers)
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=10)
        deadline = time.monotonic() + 10 * PARENT_POLL_S + 5
        while any(_alive(p) for p in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(_alive(p) for p in workers), workers
    finally:
        if parent.poll() is None:
            parent.kill()
