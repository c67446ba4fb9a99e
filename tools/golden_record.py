"""A golden record of what the system does, to hold a refactoring to "no behaviour changed".

    python tools/golden_record.py --write     # record (before the change)
    python tools/golden_record.py             # compare (after): exit 1 on any difference

For the default scenario and three example scenarios of ``data/scenarios/``, 20
seeds each, it runs :func:`lfteach.simulate` and keeps every metric, every event
(time, robot, kind, detail) and, for every array of the :class:`lfteach.SimResult`,
its shape, its NaN pattern's count, its sum and sum of squares and every 250th
step in full. The comparison allows 1e-9 (relative, with an absolute floor of
1e-9), so a rewrite that changes only the rounding of the last bits passes, and
anything a learner could see does not. ``tests/test_golden.py`` checks the first
seeds of each scenario on every run of the suite.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "tests" / "golden" / "system.json"
SCENARIOS = ("default", "no_faults.toml", "long_gps_outage.toml", "lane_change.toml")
SEEDS = tuple(range(20))
STRIDE = 250
TOL = 1e-9
ARRAYS = ("t", "truth", "estimate", "filtered", "covariance", "gps", "encoders", "camera",
          "gps_mode", "link_mode", "commands", "gps_nis", "camera_nis")  # fmt: skip


def _scenario(name: str):
    from lfteach import load_scenario

    return load_scenario() if name == "default" else load_scenario(ROOT / "data" / "scenarios" / name)


def _numbers(a: np.ndarray) -> list:
    return [float(v) if math.isfinite(v) else repr(float(v)) for v in np.asarray(a, dtype=float).ravel()]


def record_run(scenario, seed: int) -> dict:
    """What one run is, in numbers a JSON file can hold."""
    from lfteach import simulate

    res = simulate(scenario, seed=seed)
    arrays = {}
    for name in ARRAYS:
        a = np.asarray(getattr(res, name), dtype=float)
        finite = np.where(np.isfinite(a), a, 0.0)
        arrays[name] = {
            "shape": list(a.shape),
            "nan": int(np.isnan(a).sum()),
            "sum": float(finite.sum()),
            "sumsq": float((finite**2).sum()),
            "samples": _numbers(a[::STRIDE]),
        }
    return {
        "metrics": json.loads(json.dumps(res.metrics(), default=float)),
        "events": [[e.t, e.robot, e.kind, e.detail] for e in res.events],
        "arrays": arrays,
    }


def record(scenarios=SCENARIOS, seeds=SEEDS) -> dict:
    return {name: {str(seed): record_run(_scenario(name), seed) for seed in seeds} for name in scenarios}


def _close(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return a == b or abs(a - b) <= TOL * max(1.0, abs(a), abs(b))
    return a == b


def differences(expected, got, where: str = "") -> list[str]:
    """Where ``got`` differs from ``expected`` beyond :data:`TOL` (numbers) or at all (the rest)."""
    if isinstance(expected, dict) and isinstance(got, dict):
        out = [f"{where}/{k}: missing" for k in expected if k not in got]
        out += [f"{where}/{k}: unexpected" for k in got if k not in expected]
        for k in expected:
            if k in got:
                out += differences(expected[k], got[k], f"{where}/{k}")
        return out
    if isinstance(expected, list) and isinstance(got, list):
        if len(expected) != len(got):
            return [f"{where}: length {len(got)}, expected {len(expected)}"]
        out = []
        for i, (e, g) in enumerate(zip(expected, got, strict=True)):
            out += differences(e, g, f"{where}[{i}]")
        return out
    if isinstance(expected, int | float) and isinstance(got, int | float) and not isinstance(expected, bool):
        return [] if _close(float(expected), float(got)) else [f"{where}: {got!r}, expected {expected!r}"]
    return [] if expected == got else [f"{where}: {got!r}, expected {expected!r}"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="record anew (before a change)")
    args = ap.parse_args(argv)
    got = record()
    if args.write:
        RECORD.parent.mkdir(parents=True, exist_ok=True)
        RECORD.write_text(json.dumps(got, separators=(",", ":"), sort_keys=True) + "\n")
        print(f"wrote {RECORD.relative_to(ROOT)} ({len(SCENARIOS)} scenarios x {len(SEEDS)} seeds)")
        return 0
    diffs = differences(json.loads(RECORD.read_text()), got)
    for line in diffs[:30]:
        print(line, file=sys.stderr)
    if diffs:
        print(f"golden_record: {len(diffs)} differences", file=sys.stderr)
        return 1
    print(f"golden_record: {len(SCENARIOS)} scenarios x {len(SEEDS)} seeds as recorded (to {TOL})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
