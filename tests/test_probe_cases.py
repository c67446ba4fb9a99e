"""``tools/probe_cases.py``: variants of a named safety case change only what the tool says they change."""

from __future__ import annotations

import copy
import sys
from pathlib import Path

import numpy as np
import pytest
from safety_cases import BOTH_DEAF_AT_THE_TURN, CATCHING_UP_DEAF

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import probe_cases  # noqa: E402


@pytest.mark.parametrize("case", [BOTH_DEAF_AT_THE_TURN, CATCHING_UP_DEAF], ids=["both-deaf", "catching-up"])
def test_a_variant_keeps_the_path_the_convoy_and_the_faults_and_moves_what_it_says(case):
    before = copy.deepcopy(case)
    one = probe_cases.variant(case, np.random.default_rng(3))
    assert case == before                                        # the case itself is left as it is
    assert one == probe_cases.variant(case, np.random.default_rng(3))           # the seed gives the variant
    assert one != probe_cases.variant(case, np.random.default_rng(4))
    assert one["leader"] == case["leader"] and one["followers"]["count"] == case["followers"]["count"]
    assert 0.8 <= one["followers"]["desired_distance"] / case["followers"]["desired_distance"] <= 1.2
    assert 0.01 <= one["sensors"]["camera_range_std"] <= 0.1
    assert np.radians(0.3) <= one["sensors"]["camera_bearing_std"] <= np.radians(3.0)
    for new, old in zip(one["faults"], case["faults"], strict=True):
        assert (new["kind"], new["robot"]) == (old["kind"], old["robot"])
        assert new["start"] >= 0.0 and abs(new["start"] - max(old["start"], 0.0)) <= 5.0
        assert new["end"] >= new["start"] + 0.5


def test_an_unknown_case_or_no_runs_is_one_line_and_exit_2(capsys):
    assert probe_cases.main(["NO_SUCH_CASE"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "NO_SUCH_CASE" in err and "BOTH_DEAF_AT_THE_TURN" in err
    assert probe_cases.main(["BOTH_DEAF_AT_THE_TURN", "--runs", "0"]) == 2
    assert "--runs" in capsys.readouterr().err
