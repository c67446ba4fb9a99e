"""The system does what the golden record says it did (``tools/golden_record.py``), to 1e-9.

The record was taken before the "one system, written once" refactoring; it
holds metrics, events and sampled arrays of 20 seeds of four scenarios. Here the
first two seeds of each are re-run on every run of the suite;
``python tools/golden_record.py`` compares all 20.
"""

from __future__ import annotations

import copy
import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("golden_record", ROOT / "tools" / "golden_record.py")
golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(golden)
RECORD = json.loads(golden.RECORD.read_text())


@pytest.mark.parametrize("scenario", golden.SCENARIOS)
@pytest.mark.parametrize("seed", [0, 1])
def test_a_run_is_what_the_golden_record_says(scenario, seed):
    got = golden.record_run(golden._scenario(scenario), seed)
    assert golden.differences(RECORD[scenario][str(seed)], got) == []


def test_the_comparison_sees_a_change_beyond_1e_9_and_in_an_event():
    run = RECORD["default"]["0"]
    changed = copy.deepcopy(run)
    changed["metrics"]["robots"]["leader"]["rmse_position_m"] *= 1 + 1e-7
    assert len(golden.differences(run, changed)) == 1
    changed = copy.deepcopy(run)
    changed["arrays"]["estimate"]["samples"][7] += 1e-6
    assert golden.differences(run, changed)
    changed = copy.deepcopy(run)
    changed["events"][0][3] += " "
    assert golden.differences(run, changed)
    changed["arrays"]["gps"]["samples"].append(0.0)
    assert any("length" in d for d in golden.differences(run, changed))
