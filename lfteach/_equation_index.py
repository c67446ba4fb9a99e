"""The README's equation index, built from the ``Implements`` paragraphs of the docstrings.

Every public function that implements part of the paper says so in a docstring
paragraph starting with ``Implements``; the equation numbers ``(N)`` and ranges
``(N)-(M)`` in it, and section signs such as ``§VII.3``, are its references.
``tests/test_readme.py`` checks that the README's table lists exactly these.

Regenerate the table with ``python -m lfteach._equation_index --write README.md``.
"""

from __future__ import annotations

import importlib
import inspect
import re
import sys
from pathlib import Path

MODULES = (
    "angles", "kinematics", "dead_reckoning", "sensors", "ekf", "lowpass", "pid",
    "pure_pursuit", "paths", "outages", "crosscov",
)

#: The course notebook (issue "The course") where each module's idea is taught.
NOTEBOOK = {
    "angles": "06", "kinematics": "01", "dead_reckoning": "02", "ekf": "02b, 03, 04",
    "lowpass": "07", "pid": "08, 11b", "pure_pursuit": "09", "paths": "09", "outages": "10, 11",
    "crosscov": "13b",
}
SENSOR_NOTEBOOK = {"gps_fix_to_fuse": "10", "gps": "04", "encoder": "05", "camera": "06", "noise": "04"}

BEGIN, END = "<!-- equation-index:begin -->", "<!-- equation-index:end -->"

_RANGE = re.compile(r"\((\d+)\)\s*[-–]\s*\((\d+)\)")
_SINGLE = re.compile(r"\((\d+)\)")
_SECTION = re.compile(r"§([IVX]+(?:\.\d+)?)")


def references(text: str) -> tuple[set[int], set[str]]:
    """Equation numbers and sections cited in a piece of text."""
    eqs: set[int] = set()
    for a, b in _RANGE.findall(text):
        eqs.update(range(int(a), int(b) + 1))
    eqs.update(int(n) for n in _SINGLE.findall(_RANGE.sub("", text)))
    return eqs, set(_SECTION.findall(text))


def implements_paragraph(doc: str | None) -> str | None:
    """The docstring paragraph that starts with ``Implements``, joined into one line."""
    if not doc:
        return None
    for para in re.split(r"\n\s*\n", inspect.cleandoc(doc)):
        if para.lstrip().startswith("Implements"):
            return " ".join(line.strip() for line in para.splitlines())
    return None


def _format_refs(eqs: set[int], secs: set[str]) -> str:
    parts, run = [], []
    for n in sorted(eqs):
        if run and n == run[-1] + 1:
            run.append(n)
            continue
        if run:
            parts.append(f"({run[0]})" if len(run) == 1 else f"({run[0]})–({run[-1]})")
        run = [n]
    if run:
        parts.append(f"({run[0]})" if len(run) == 1 else f"({run[0]})–({run[-1]})")
    parts += [f"§{s}" for s in sorted(secs)]
    return ", ".join(parts)


def collect() -> list[tuple[str, str, str, str]]:
    """Rows ``(refs, meaning, function, notebook)`` for every documented public function."""
    rows = []
    for mod_name in MODULES:
        mod = importlib.import_module(f"lfteach.{mod_name}")
        for name in getattr(mod, "__all__", []):
            obj = getattr(mod, name)
            if not inspect.isfunction(obj):
                continue
            para = implements_paragraph(obj.__doc__)
            if para is None:
                continue
            eqs, secs = references(para)
            if not eqs and not secs:
                continue
            meaning = inspect.cleandoc(obj.__doc__).splitlines()[0].rstrip(".").replace("|", "/")
            nb = NOTEBOOK.get(mod_name, "")
            if mod_name == "sensors":
                nb = next((v for k, v in SENSOR_NOTEBOOK.items() if k in name), "04")
            rows.append((_format_refs(eqs, secs), meaning, f"lfteach.{mod_name}.{name}", nb,
                         min(eqs) if eqs else 100))
    rows.sort(key=lambda r: (r[4], r[2]))
    return [r[:4] for r in rows]


def table() -> str:
    lines = ["| Eq. | meaning | function | notebook |", "|---|---|---|---|"]
    lines += [f"| {r} | {m} | `{f}` | {nb} |" for r, m, f, nb in collect()]
    return "\n".join(lines)


def readme_pairs(readme_text: str) -> dict[str, tuple[set[int], set[str]]]:
    """Function -> references, as the README's table lists them."""
    try:
        body = readme_text.split(BEGIN, 1)[1].split(END, 1)[0]
    except IndexError:
        raise ValueError(f"README has no {BEGIN} ... {END} section") from None
    out = {}
    for line in body.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 4 or not cells[2].startswith("`"):
            continue
        out[cells[2].strip("`")] = references(cells[0])
    return out


def docstring_pairs() -> dict[str, tuple[set[int], set[str]]]:
    return {f: references(r) for r, _, f, _ in collect()}


def main(argv: list[str]) -> int:
    if len(argv) == 2 and argv[0] == "--write":
        path = Path(argv[1])
        text = path.read_text()
        head, rest = text.split(BEGIN, 1)
        _, tail = rest.split(END, 1)
        path.write_text(f"{head}{BEGIN}\n{table()}\n{END}{tail}")
        return 0
    print(table())
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
