"""Tag every exercise check with its notebook and exercise number, from the solution notebooks.

    python tools/tag_exercises.py            # insert or correct @exercise("NN", N) above each check
    python tools/tag_exercises.py --check    # exit 1 if any tag is missing, wrong or stale (change nothing)
    python tools/tag_exercises.py --list     # print which check belongs to which exercise

The solution notebooks (``notebooks/solutions/*.ipynb``) are the source. Under
each heading ``### Exercise N (warm-up): ...`` / ``### Exercise N (transfer):
...`` of notebook ``NN-...``, every call in a code cell of a ``check_*`` function
of a topic module ``lfteach.exercises.<topic>`` (``check_xxx(...)`` imported by
name, or ``ex.check_xxx(...)`` through a module alias) belongs to that exercise;
its section ends at the next heading of level 1-3. The tool then makes each such
function in ``lfteach/exercises/<topic>.py`` carry exactly one
``@exercise("NN", N)`` of :mod:`lfteach.progress` as its outermost decorator
(inserted, or its arguments corrected), removes the tag from functions no
notebook calls any more, and adds ``from lfteach.progress import exercise`` in
its sorted place among the module's ``from lfteach...`` imports (removing it
where no tag is left). Running it twice changes nothing the second time.

Exit codes: 0 done (or, with ``--check``, all in order); 1 with ``--check``, some
tag to change (each is listed); 2 the notebooks and modules do not fit together
(a check called under two different exercises, a check that is not a function of
its module, a notebook that does not parse). An exercise heading with no check
call under it is reported on stderr (its progress can never show "passed") but
does not change the exit code.
"""

from __future__ import annotations

import argparse
import ast
import json
import re
import sys
from pathlib import Path
from typing import NamedTuple

ROOT = Path(__file__).resolve().parents[1]

__all__ = ["Change", "CheckUse", "TagError", "main", "plan", "scan_notebooks", "tag_module"]

TOPIC = re.compile(r"^lfteach\.exercises\.([a-z][a-z0-9_]*)$")
NOTEBOOK = re.compile(r"^(\d\d[a-z]?)-")
HEADING = re.compile(r"^(#{1,3})\s+(.*)$")
EXERCISE = re.compile(r"^Exercise (\d+)(?: \([^)]*\))?:")
IMPORT_LINE = "from lfteach.progress import exercise"


class TagError(Exception):
    """The notebooks and the check modules do not fit together (exit code 2)."""


class CheckUse(NamedTuple):
    """One call of a check under an exercise heading."""

    module: str  # "lfteach.exercises.kinematics"
    function: str  # "check_body_to_wheel"
    notebook: str  # "01"
    exercise: int  # 1
    where: str  # "01-kinematics.ipynb, cell 01-kinematics-23"


class Change(NamedTuple):
    """One change the tool makes (or, with --check, would make) to a module."""

    path: Path
    what: str


def _cells(path: Path) -> list[dict]:
    try:
        return json.loads(path.read_text(encoding="utf-8"))["cells"]
    except (OSError, ValueError, KeyError) as exc:
        raise TagError(f"{path}: not a readable notebook ({exc})") from None


def _source(cell: dict) -> str:
    src = cell.get("source", "")
    return "".join(src) if isinstance(src, list) else str(src)


def _parse(code: str, where: str) -> ast.AST | None:
    # IPython magics and shell lines are not Python
    lines = ["" if ln.lstrip().startswith(("%", "!")) else ln for ln in code.split("\n")]
    try:
        return ast.parse("\n".join(lines))
    except SyntaxError as exc:
        print(f"tag_exercises: {where}: skipped, not Python ({exc.msg}, line {exc.lineno})", file=sys.stderr)
        return None


def _topic_modules(root: Path) -> set[str]:
    folder = root / "lfteach" / "exercises"
    return {p.stem for p in folder.glob("*.py") if not p.stem.startswith("_")}


def _aliases(trees: list[ast.AST], topics: set[str]) -> tuple[dict[str, tuple[str, str]], dict[str, str]]:
    """Names bound to a topic module's function, and names (or dotted paths) bound to a topic module."""
    functions: dict[str, tuple[str, str]] = {}
    modules: dict[str, str] = {}
    for tree in trees:
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                m = TOPIC.match(node.module)
                if m and m.group(1) in topics:
                    for a in node.names:
                        functions[a.asname or a.name] = (node.module, a.name)
                elif node.module == "lfteach.exercises":
                    for a in node.names:
                        if a.name in topics:
                            modules[a.asname or a.name] = f"lfteach.exercises.{a.name}"
            elif isinstance(node, ast.Import):
                for a in node.names:
                    m = TOPIC.match(a.name)
                    if m and m.group(1) in topics:
                        modules[a.asname or a.name] = a.name
    return functions, modules


def _dotted(node: ast.AST) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        head = _dotted(node.value)
        return None if head is None else f"{head}.{node.attr}"
    return None


def _calls(tree: ast.AST, functions, modules) -> list[tuple[str, str]]:
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        if isinstance(f, ast.Name) and f.id in functions:
            module, name = functions[f.id]
            if name.startswith("check_"):
                found.append((module, name))
        elif isinstance(f, ast.Attribute) and f.attr.startswith("check_"):
            head = _dotted(f.value)
            if head in modules:
                found.append((modules[head], f.attr))
    return found


def scan_notebooks(root: Path = ROOT) -> tuple[list[CheckUse], list[str]]:
    """The check calls under exercise headings of every solution notebook, and the exercises without one.

    Returns
    -------
    (list of CheckUse, list of str)
        The calls, in notebook order; ``"NN exercise N (file)"`` for each exercise
        heading with no check call under it.
    """
    topics = _topic_modules(root)
    uses: list[CheckUse] = []
    bare: list[str] = []
    for path in sorted((root / "notebooks" / "solutions").glob("*.ipynb")):
        m = NOTEBOOK.match(path.name)
        if not m:
            continue
        number = m.group(1)
        cells = _cells(path)
        trees = {}
        for k, cell in enumerate(cells):
            if cell.get("cell_type") == "code":
                tree = _parse(_source(cell), f"{path.name}, cell {cell.get('id', k + 1)}")
                if tree is not None:
                    trees[k] = tree
        functions, modules = _aliases(list(trees.values()), topics)
        current: int | None = None
        seen: dict[int, int] = {}
        for k, cell in enumerate(cells):
            if cell.get("cell_type") == "markdown":
                fenced = False
                for line in _source(cell).split("\n"):
                    if line.lstrip().startswith("```"):
                        fenced = not fenced
                        continue
                    h = None if fenced else HEADING.match(line)
                    if h:
                        e = EXERCISE.match(h.group(2)) if len(h.group(1)) == 3 else None
                        current = int(e.group(1)) if e else None
                        if current is not None:
                            seen.setdefault(current, 0)
            elif k in trees and current is not None:
                for module, name in _calls(trees[k], functions, modules):
                    uses.append(CheckUse(module, name, number, current,
                                         f"{path.name}, cell {cell.get('id', k + 1)}"))
                    seen[current] += 1
        bare += [f"{number} exercise {n} ({path.name})" for n, count in seen.items() if count == 0]
    return uses, bare


def plan(uses: list[CheckUse]) -> dict[str, dict[str, tuple[str, int]]]:
    """Module to {function: (notebook, exercise)}; :class:`TagError` for a check used by two exercises."""
    wanted: dict[str, dict[str, tuple[str, int]]] = {}
    first: dict[tuple[str, str], CheckUse] = {}
    for use in uses:
        key = (use.module, use.function)
        tag = (use.notebook, use.exercise)
        if key in first and (first[key].notebook, first[key].exercise) != tag:
            other = first[key]
            raise TagError(
                f"{use.module}.{use.function} is called under notebook {other.notebook} exercise "
                f"{other.exercise} ({other.where}) and under notebook {use.notebook} exercise {use.exercise} "
                f"({use.where}); a check belongs to one exercise: give one of them a check of its own"
            )
        first.setdefault(key, use)
        wanted.setdefault(use.module, {})[use.function] = tag
    return wanted


def _tag_of(dec: ast.expr) -> tuple[str, int] | bool | None:
    """(notebook, number) of an ``@exercise(...)`` decorator, False if it is another decorator."""
    if not isinstance(dec, ast.Call):
        return False
    f = dec.func
    if not ((isinstance(f, ast.Name) and f.id == "exercise")
            or (isinstance(f, ast.Attribute) and f.attr == "exercise" and _dotted(f.value) in
                ("progress", "lfteach.progress"))):
        return False
    args = dec.args
    if (len(args) == 2 and not dec.keywords and isinstance(args[0], ast.Constant)
            and isinstance(args[0].value, str) and isinstance(args[1], ast.Constant)
            and isinstance(args[1].value, int)):
        return args[0].value, args[1].value
    return None  # an @exercise(...) we cannot read: replaced


def _decorator_text(tag: tuple[str, int]) -> str:
    return f'@exercise("{tag[0]}", {tag[1]})'


def tag_module(path: Path, wanted: dict[str, tuple[str, int]]) -> tuple[str, list[Change]]:
    """The module's new source with the tags ``wanted`` (function to (notebook, exercise)), and the changes.

    Raises
    ------
    TagError
        A wanted function is not a function defined at the top of the module.
    """
    text = path.read_text(encoding="utf-8")
    tree = ast.parse(text)
    lines = text.splitlines(keepends=True)
    defs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)}
    missing = sorted(set(wanted) - set(defs))
    if missing:
        raise TagError(f"{path}: the notebooks call {', '.join(missing)}, which the module does not define "
                       "at its top level")
    edits: list[tuple[int, int, list[str]]] = []  # (first line index, end index exclusive, new lines)
    changes: list[Change] = []
    tagged_after = 0
    for name, node in defs.items():
        tags = [(d, _tag_of(d)) for d in node.decorator_list]
        ours = [(d, t) for d, t in tags if t is not False]
        want = wanted.get(name)
        indent = " " * node.col_offset
        if want is not None:
            tagged_after += 1
        outermost = bool(ours) and node.decorator_list[0] is ours[0][0]
        if want is not None and len(ours) == 1 and ours[0][1] == want and outermost:
            continue  # already right, and outermost
        for d, t in ours:  # remove every tag of ours; the wanted one goes back on top
            edits.append((d.lineno - 1, d.end_lineno, []))
            if want is None:
                shown = _decorator_text(t) if t else "@exercise(...)"
                changes.append(Change(path, f"{name}: removed {shown} (no notebook calls it)"))
        if want is not None:
            top = (node.decorator_list[0].lineno if node.decorator_list else node.lineno) - 1
            edits.append((top, top, [f"{indent}{_decorator_text(want)}\n"]))
            old = [t for _, t in ours]
            if not old:
                changes.append(Change(path, f"{name}: added {_decorator_text(want)}"))
            elif old == [want]:
                changes.append(Change(path, f"{name}: {_decorator_text(want)} moved above its decorators"))
            else:
                shown = ", ".join(_decorator_text(t) if t else "@exercise(...)" for t in old)
                changes.append(Change(path, f"{name}: {shown} corrected to {_decorator_text(want)}"))
    edits += _import_edit(tree, lines, path, changes, need=tagged_after > 0)
    for start, end, new in sorted(edits, key=lambda e: (e[0], e[1]), reverse=True):
        lines[start:end] = new
    return "".join(lines), changes


def _import_edit(tree: ast.Module, lines, path: Path, changes: list[Change], *, need: bool):
    """Add ``from lfteach.progress import exercise`` in its sorted place, or remove it when unused."""
    top_imports = [n for n in tree.body if isinstance(n, ast.ImportFrom) and n.level == 0 and n.module]
    ours = [n for n in top_imports if n.module == "lfteach.progress"]
    has = any(a.name == "exercise" and a.asname is None for n in ours for a in n.names)
    if need and not has:
        if ours:  # from lfteach.progress import something_else: add ours as a line of its own after it
            at = ours[-1].end_lineno
        else:
            first_party = [n for n in top_imports if n.module.split(".")[0] == "lfteach"]
            after = [n for n in first_party if n.module.lower() > "lfteach.progress"]
            before = [n for n in first_party if n.module.lower() < "lfteach.progress"]
            if after:
                at = after[0].lineno - 1
            elif before:
                at = before[-1].end_lineno
            else:
                imports = [n for n in tree.body if isinstance(n, ast.Import | ast.ImportFrom)]
                at = imports[-1].end_lineno if imports else 0
        changes.append(Change(path, f"added `{IMPORT_LINE}`"))
        return [(at, at, [IMPORT_LINE + "\n"])]
    if not need and has:
        edits = []
        for n in ours:
            if [a.name for a in n.names] == ["exercise"]:
                edits.append((n.lineno - 1, n.end_lineno, []))
                changes.append(Change(path, f"removed `{IMPORT_LINE}` (no check is tagged)"))
        return edits
    return []


def main(argv=None, root: Path | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="tag_exercises", description=__doc__.splitlines()[0],
        epilog="The rules are in the module docstring: python -m pydoc tools/tag_exercises.py",
    )  # fmt: skip
    what = ap.add_mutually_exclusive_group()
    what.add_argument("--check", action="store_true",
                      help="change nothing; exit 1 if any tag is missing, wrong or stale")
    what.add_argument("--list", action="store_true",
                      help="print notebook, exercise and check, one a line, and change nothing")
    ap.add_argument("--root", metavar="DIR", type=Path,
                    help="the repository (default: the one this tool is in)")
    args = ap.parse_args(argv)
    root = (args.root or root or ROOT).resolve()
    try:
        uses, bare = scan_notebooks(root)
        wanted = plan(uses)
        if args.list:
            for module, functions in sorted(wanted.items()):
                for name, (nb, n) in sorted(functions.items(), key=lambda kv: (kv[1], kv[0])):
                    print(f"{nb} {n} {module}.{name}")
            return 0
        folder = root / "lfteach" / "exercises"
        all_changes: list[Change] = []
        for path in sorted(folder.glob("*.py")):
            if path.stem.startswith("_"):
                continue
            new, changes = tag_module(path, wanted.get(f"lfteach.exercises.{path.stem}", {}))
            all_changes += changes
            if changes and not args.check:
                path.write_text(new, encoding="utf-8")
    except TagError as exc:
        print(f"tag_exercises: {exc}", file=sys.stderr)
        return 2
    for b in bare:
        print(f"tag_exercises: warning: {b} calls no check of lfteach.exercises.<topic> (its progress can "
              "never show passed)", file=sys.stderr)
    n_tags = sum(len(f) for f in wanted.values())
    for c in all_changes:
        rel = c.path.relative_to(root) if c.path.is_relative_to(root) else c.path
        print(f"{'would change' if args.check else 'changed'} {rel}: {c.what}",
              file=sys.stderr if args.check else sys.stdout)
    if args.check:
        if all_changes:
            print(f"tag_exercises: {len(all_changes)} tag(s) out of date (run python tools/tag_exercises.py)",
                  file=sys.stderr)
            return 1
        print(f"tag_exercises: all {n_tags} checks carry their exercise's tag")
        return 0
    print(f"tag_exercises: {n_tags} checks in {len(wanted)} modules; {len(all_changes)} change(s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
