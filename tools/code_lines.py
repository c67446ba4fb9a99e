"""Count the code lines of the library: no docstrings, no comments, no blank lines.

    python tools/code_lines.py              # lfteach/ without lessons/ and exercises/, per module
    python tools/code_lines.py --all        # every module of lfteach/

The measure of issue "One system, written once" (item 7). A line counts when it
holds at least one token of code; a docstring (the first statement of a module,
class or function, when it is a string) counts for none of its lines.
"""

from __future__ import annotations

import argparse
import ast
import io
import sys
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LEFT_OUT = ("lessons", "exercises")


def _docstring_lines(tree: ast.AST) -> set[int]:
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                lines.update(range(body[0].lineno, body[0].end_lineno + 1))
    return lines


def code_lines(source: str) -> int:
    """The number of lines of ``source`` that hold code.

    Examples
    --------
    >>> source = "'Doc.'\\n\\n# a comment\\nx = 1  # and one\\n\\ndef f():\\n    'Doc.'\\n    return x\\n"
    >>> code_lines(source)
    3
    """
    skip = _docstring_lines(ast.parse(source))
    lines: set[int] = set()
    ignore = {tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT,
              tokenize.ENCODING, tokenize.ENDMARKER}  # fmt: skip
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type in ignore:
            continue
        lines.update(n for n in range(tok.start[0], tok.end[0] + 1) if n not in skip)
    return len(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--all", action="store_true", help="count lessons/ and exercises/ too")
    args = ap.parse_args(argv)
    counts = {}
    for path in sorted((ROOT / "lfteach").rglob("*.py")):
        rel = path.relative_to(ROOT / "lfteach")
        if not args.all and rel.parts[0] in LEFT_OUT:
            continue
        counts[rel.as_posix()] = code_lines(path.read_text(encoding="utf-8"))
    width = max(len(name) for name in counts)
    for name, n in sorted(counts.items(), key=lambda kv: -kv[1]):
        print(f"{name:<{width}}  {n:6d}")
    print(f"{'total':<{width}}  {sum(counts.values()):6d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
