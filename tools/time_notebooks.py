"""Time every course notebook, both sets, as CI runs them (nbval), and print a Markdown table.

    python tools/time_notebooks.py            # all notebooks
    python tools/time_notebooks.py 04 05      # some

Each notebook runs in its own ``pytest --nbval-lax --nbval-current-env`` call,
so the time includes starting a kernel, as in CI. Record the table, with the
machine, in benchmarks/README.md.
"""

from __future__ import annotations

import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str]) -> int:
    wanted = set(argv)
    rows, total = [], 0.0
    for sol in sorted((ROOT / "notebooks" / "solutions").glob("*.ipynb")):
        if wanted and sol.stem.split("-")[0] not in wanted:
            continue
        times = []
        for path in (sol, ROOT / "notebooks" / "exercises" / sol.name):
            t0 = time.perf_counter()
            proc = subprocess.run(
                [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(path)],
                cwd=ROOT,
                capture_output=True,
                text=True,
            )
            dt = time.perf_counter() - t0
            total += dt
            times.append(f"{dt:.1f}" + ("" if proc.returncode == 0 else " (FAILED)"))
        rows.append(f"| {sol.stem} | {times[0]} | {times[1]} |")
    print(f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}")
    print("| notebook | solutions [s] | exercises [s] |")
    print("|---|---|---|")
    print("\n".join(rows))
    print(f"| **total** | | **{total:.0f} s** |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
