"""Probe the neighbourhood of a named safety case, by hand: its variants, each checked by the safety property.

    python tools/probe_cases.py BOTH_DEAF_AT_THE_TURN               # 50 variants
    python tools/probe_cases.py HELD_WHERE_IT_SEEMED --runs 30 --seed 7

A case of ``tests/safety_cases.py`` is one point of a kind of failure; the long
fuzzing run finds such points rarely (about one in a thousand examples). A variant
keeps the case's path, convoy and faults and draws afresh what should not matter:
the seed, the camera's range noise (0.01-0.1 m) and bearing noise (0.3-3 degrees),
each fault moved by up to 5 s either way, the desired distance within 20 %. Each
variant runs through ``check_safety`` of ``tests/test_safety.py``; a failing one is
printed as a line of JSON that ``load_scenario().with_values`` takes, ready to
become a case of its own. The same ``--seed`` gives the same variants.
"""

from __future__ import annotations

import argparse
import copy
import json
import logging
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import safety_cases  # noqa: E402
from test_safety import _scenario, check_safety  # noqa: E402

from lfteach import simulate  # noqa: E402

CASES = sorted(name for name, value in vars(safety_cases).items()
               if name.isupper() and isinstance(value, dict))


def variant(case: dict, rng: np.random.Generator) -> dict:
    """One variant of ``case`` (see the module docstring): a new dict, ``case`` is left as it is."""
    data = copy.deepcopy(case)
    for key in ("simulation", "sensors", "followers"):
        data.setdefault(key, {})
    data["simulation"]["seed"] = int(rng.integers(2**31))
    data["sensors"]["camera_range_std"] = float(rng.uniform(0.01, 0.1))
    data["sensors"]["camera_bearing_std"] = float(np.radians(rng.uniform(0.3, 3.0)))
    for fault in data.get("faults", []):
        fault["start"] = max(0.0, fault["start"] + float(rng.uniform(-5.0, 5.0)))
        if "end" in fault:
            fault["end"] = max(fault["end"] + float(rng.uniform(-5.0, 5.0)), fault["start"] + 0.5)
    desired = data["followers"].get("desired_distance", 4.0)
    data["followers"]["desired_distance"] = float(desired * rng.uniform(0.8, 1.2))
    return data


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", help="a case of tests/safety_cases.py: " + ", ".join(CASES))
    ap.add_argument("--runs", type=int, default=50, help="how many variants (default 50)")
    ap.add_argument("--seed", type=int, default=0, help="the seed of the variants (default 0)")
    args = ap.parse_args(argv)
    if args.case not in CASES:
        print(f"probe_cases: case: no {args.case!r} in tests/safety_cases.py (one of: {', '.join(CASES)})",
              file=sys.stderr)
        return 2
    if args.runs < 1:
        print(f"probe_cases: --runs: at least 1, got {args.runs}", file=sys.stderr)
        return 2
    logging.disable(logging.WARNING)  # the monitors' messages are not what is probed
    rng = np.random.default_rng(args.seed)
    failing = 0
    for i in range(args.runs):
        data = variant(getattr(safety_cases, args.case), rng)
        sc = _scenario(data)
        try:
            check_safety(sc, simulate(sc))
        except AssertionError as exc:
            failing += 1
            print(f"variant {i}: {str(exc).splitlines()[0]}\n{json.dumps(data)}")
    print(f"{args.case}: {failing} of {args.runs} variants failing (seed {args.seed})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
