"""The status enum (models/status.py): the SPEC's RESULT statuses, plain JSON strings."""
from __future__ import annotations

import json
import re

from slipfit.models.status import FIT_STATUSES, SIMULATION_STATUSES, SPEC_STATUSES, Status
from slipfit.ocp.solve import solve


def test_spec_statuses_are_the_specs(shared_dir):
    spec = (shared_dir / "SPEC.md").read_text()
    line = re.search(r'RESULT: \{"status": ([^,]*(?:\|[^,]*)*),', spec).group(1)
    names = set(re.findall(r'"([a-z_]+)"', line))
    assert {str(s) for s in SPEC_STATUSES} == names


def test_values_compare_and_serialise_as_strings():
    assert Status.SOLVED == "solved" and f"{Status.FAILED_VERIFICATION}" == "failed_verification"
    assert json.loads(json.dumps({"s": Status.TIMEOUT})) == {"s": "timeout"}
    assert len({str(s) for s in Status}) == len(Status)
    assert Status.SIMULATED in SIMULATION_STATUSES and Status.ERROR in FIT_STATUSES
    bad = solve({"model": {"cop": "nope"}})
    assert bad["status"] == Status.INVALID_INPUT and type(bad["status"]) is str
