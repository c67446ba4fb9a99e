"""The long fuzzing run, by hand: every fuzz property with 10^4 fresh random examples.

    python tools/fuzz_long.py                 # 10^4 examples per property (about half an hour)
    python tools/fuzz_long.py --examples 500  # a shorter run

It runs ``pytest tests/test_fuzz_*.py`` with ``LFTEACH_FUZZ=long`` (see
``tests/strategies.py``), then prints a Markdown table (property, examples run,
failures, time) and the machine it ran on, for the README's reliability section.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FILES = ("tests/test_fuzz_scenarios.py", "tests/test_fuzz_inputs.py", "tests/test_fuzz_streams.py")
_TEST = re.compile(r"^(tests/test_fuzz_\w+\.py::\w+):\s*$")
_PHASE = re.compile(r"^\s*- during (\w+) phase \(([\d.]+) seconds\):")
_COUNTS = re.compile(r"(\d+) passing(?: examples?)?, (\d+) failing")


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def parse(output: str) -> dict:
    """``{test: {"examples": n, "failing": m, "seconds": s}}`` from ``--hypothesis-show-statistics``."""
    stats, test, phase = {}, None, None
    for line in output.splitlines():
        if m := _TEST.match(line):
            test = m.group(1)
            stats[test] = {"examples": 0, "failing": 0, "seconds": 0.0}
        elif test and (m := _PHASE.match(line)):
            phase = m.group(1)
            stats[test]["seconds"] += float(m.group(2))
        elif test and phase == "generate" and (m := _COUNTS.search(line)):
            stats[test]["examples"] += int(m.group(1)) + int(m.group(2))
            stats[test]["failing"] += int(m.group(2))
    return stats


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--examples", type=int, default=10_000, help="examples per property (default 10^4)")
    parser.add_argument("--log", default="fuzz_long.log", help="file for pytest's full output")
    parser.add_argument("-k", dest="select", default=None, help="only the properties pytest -k selects")
    args = parser.parse_args(argv)
    env = dict(os.environ, LFTEACH_FUZZ="long", LFTEACH_FUZZ_EXAMPLES=str(args.examples))
    cmd = [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q", "--hypothesis-show-statistics",
           "-o", "addopts=", "-W", "error::RuntimeWarning", *FILES]
    if args.select:
        cmd += ["-k", args.select]
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    stats = parse(proc.stdout)
    import hypothesis

    print(f"Long fuzzing run: {args.examples} examples per property, {time.strftime('%Y-%m-%d')}, "
          f"{wall / 60:.1f} min wall time on {os.cpu_count()} x {_cpu()}, Python "
          f"{platform.python_version()}, hypothesis {hypothesis.__version__}; "
          f"pytest exit code {proc.returncode}")
    print()
    print("| property | examples | failing | time (s) |")
    print("|---|---:|---:|---:|")
    for test, s in stats.items():
        print(f"| `{test.split('::')[1]}` | {s['examples']} | {s['failing']} | {s['seconds']:.0f} |")
    log = Path(args.log)
    log.write_text(proc.stdout + proc.stderr)
    print()
    print(f"full pytest output (failing examples with their @reproduce_failure blobs): {log}")
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main())
