"""Generate the exercise notebooks from the solution notebooks (the source).

    python tools/make_exercises.py            # write notebooks/exercises/*.ipynb
    python tools/make_exercises.py --check    # exit 1 if any is out of date (CI runs this as a test)

What changes from a solution notebook to its exercise notebook:

* In a code cell, the lines between ``# BEGIN SOLUTION`` and ``# END SOLUTION``
  are replaced by one placeholder line at the marker's indentation. By default it
  is ``raise NotImplementedError  # your code here`` (for the body of a function).
  At the top level of a cell a ``raise`` would stop the notebook, so there the
  marker names its placeholder: ``# BEGIN SOLUTION: answer = None`` becomes
  ``answer = None  # your answer here``.
* Lines ending in ``# solution-check`` are dropped (they assert that the
  solution passes its check; an exercise notebook must run with no attempt).
* In a markdown cell, everything between ``<!-- BEGIN SOLUTION -->`` and
  ``<!-- END SOLUTION -->`` is replaced by a pointer to the solution notebook.
* Outputs and execution counts are cleared; the first cell says it is generated.

The notebooks are JSON; this script reads and writes them with ``json`` only, in
the layout nbformat writes (one-space indent, sorted keys), so a diff shows the
real change.
"""

from __future__ import annotations

import argparse
import copy
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOLUTIONS = ROOT / "notebooks" / "solutions"
EXERCISES = ROOT / "notebooks" / "exercises"

BEGIN = re.compile(r"^(?P<indent>[ \t]*)# BEGIN SOLUTION(?::\s*(?P<placeholder>.+?))?\s*$")
END = re.compile(r"^[ \t]*# END SOLUTION\s*$")
MD_REGION = re.compile(r"<!-- BEGIN SOLUTION -->.*?<!-- END SOLUTION -->", re.S)
BANNER = (
    "> **Exercise version.** Generated from `notebooks/solutions/{name}` by `tools/make_exercises.py`: "
    "edit the solution notebook, not this one. Your work goes where a cell says *your code here*."
)


class NotebookError(ValueError):
    """A solution notebook breaks the marker rules; the message names the file and the cell."""


def _source(cell) -> list[str]:
    src = cell.get("source", "")
    text = "".join(src) if isinstance(src, list) else src
    return text.split("\n")


def _set_source(cell, lines: list[str]) -> None:
    text = "\n".join(lines)
    parts = text.split("\n")
    cell["source"] = [p + "\n" for p in parts[:-1]] + ([parts[-1]] if parts[-1] else [])


def strip_code(lines: list[str], where: str) -> list[str]:
    """Replace each solution region of one code cell by its placeholder line."""
    out, i = [], 0
    while i < len(lines):
        m = BEGIN.match(lines[i])
        if not m:
            if END.match(lines[i]):
                raise NotebookError(f"{where}: '# END SOLUTION' without a '# BEGIN SOLUTION' (line {i + 1})")
            if not lines[i].rstrip().endswith("# solution-check"):
                out.append(lines[i])
            i += 1
            continue
        indent, placeholder = m.group("indent"), m.group("placeholder")
        j = i + 1
        while j < len(lines) and not END.match(lines[j]):
            if BEGIN.match(lines[j]):
                raise NotebookError(f"{where}: nested '# BEGIN SOLUTION' (line {j + 1})")
            j += 1
        if j == len(lines):
            raise NotebookError(f"{where}: '# BEGIN SOLUTION' (line {i + 1}) has no '# END SOLUTION'")
        if placeholder:
            out.append(f"{indent}{placeholder}  # your answer here")
        elif indent == "":
            raise NotebookError(
                f"{where}: a top-level solution region (line {i + 1}) needs a placeholder, e.g. "
                "'# BEGIN SOLUTION: answer = None' (a bare raise would stop the notebook)"
            )
        else:
            out.append(f"{indent}raise NotImplementedError  # your code here")
        i = j + 1
    return out


def make_exercise(notebook: dict, name: str) -> dict:
    """The exercise version of one solution notebook (a new dict)."""
    nb = copy.deepcopy(notebook)
    for k, cell in enumerate(nb.get("cells", [])):
        where = f"{name}, cell {k + 1}"
        if cell.get("cell_type") == "code":
            _set_source(cell, strip_code(_source(cell), where))
            cell["outputs"] = []
            cell["execution_count"] = None
        elif cell.get("cell_type") == "markdown":
            text = "\n".join(_source(cell))
            if "<!-- BEGIN SOLUTION -->" in text and not MD_REGION.search(text):
                raise NotebookError(f"{where}: '<!-- BEGIN SOLUTION -->' has no '<!-- END SOLUTION -->'")
            text = MD_REGION.sub(f"*The solution is in `notebooks/solutions/{name}`.*", text)
            _set_source(cell, text.split("\n"))
    banner = {
        "cell_type": "markdown",
        "id": "generated-banner",
        "metadata": {"tags": ["generated"]},
        "source": [],
    }
    _set_source(banner, [BANNER.format(name=name)])
    nb["cells"] = [banner, *nb.get("cells", [])]
    return nb


def dumps(nb: dict) -> str:
    """Notebook JSON as nbformat writes it."""
    return json.dumps(nb, indent=1, sort_keys=True, ensure_ascii=False) + "\n"


def build(check: bool = False) -> list[str]:
    """Write (or, with ``check``, compare) every exercise notebook; returns the stale or written names."""
    EXERCISES.mkdir(parents=True, exist_ok=True)
    changed = []
    expected = set()
    for src in sorted(SOLUTIONS.glob("*.ipynb")):
        try:
            nb = json.loads(src.read_text())
        except json.JSONDecodeError as exc:
            raise NotebookError(f"{src.name}: not valid notebook JSON ({exc})") from None
        text = dumps(make_exercise(nb, src.name))
        dst = EXERCISES / src.name
        expected.add(dst.name)
        if not dst.exists() or dst.read_text() != text:
            changed.append(dst.name)
            if not check:
                dst.write_text(text)
    for extra in sorted(EXERCISES.glob("*.ipynb")):
        if extra.name not in expected:
            changed.append(extra.name)
            if not check:
                extra.unlink()
    return changed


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
