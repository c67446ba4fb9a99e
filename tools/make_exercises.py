"""Generate the exercise notebooks from the solution notebooks (the source).

    python tools/make_exercises.py            # write notebooks/exercises/*.ipynb
    python tools/make_exercises.py --check    # exit 1 if any is out of date (CI runs this as a test)

A thin command around the course's one generator, ``lfteach._exercisegen`` (its
docstring lists what changes from a solution notebook to its exercise notebook);
``lfteach course export --nbgrader`` runs the same generator inside nbgrader.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from a clone without lfteach installed
    sys.path.insert(0, str(ROOT))

from lfteach._exercisegen import (  # noqa: E402
    EXERCISES,
    SOLUTIONS,
    NotebookError,
    build,
    dumps,
    make_exercise,
    strip_code,
)

__all__ = ["EXERCISES", "SOLUTIONS", "NotebookError", "build", "dumps", "main", "make_exercise", "strip_code"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--check", action="store_true", help="only check that the exercise notebooks are up to date"
    )
    args = ap.parse_args(argv)
    try:
        changed = build(check=args.check)
    except NotebookError as exc:
        print(f"make_exercises: {exc}", file=sys.stderr)
        return 2
    if args.check and changed:
        print(
            "make_exercises: out of date: " + ", ".join(changed) + " (run python tools/make_exercises.py)",
            file=sys.stderr,
        )
        return 1
    for name in changed:
        print(f"wrote notebooks/exercises/{name}" if (EXERCISES / name).exists() else f"removed {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
