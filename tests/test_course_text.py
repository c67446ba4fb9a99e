"""The course's text: short cells, and exercises that say what kind they are (issue 16).

* No markdown cell of a solution notebook is over :data:`MAX_WORDS` words (the exercise
  notebooks are generated from them: their cells are the same or shorter).
* Every exercise heading says its kind, ``### Exercise N (warm-up): ...`` (the answer is
  essentially on screen) or ``### Exercise N (transfer): ...`` (the idea applied to a case
  the notebook did not work); every lesson after 00 has a transfer exercise, and the
  course has at least :data:`MIN_TRANSFER` of them; a notebook numbers its exercises 1, 2, 3, ...
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from lfteach.course import COURSE

ROOT = Path(__file__).resolve().parents[1]
MAX_WORDS = 200
MIN_TRANSFER = 20
HEADING = re.compile(r"^### Exercise (\d+)(?: \(([^)]*)\))?:", re.M)
KINDS = ("warm-up", "transfer")


def _markdown(slug: str) -> list[tuple[str, str]]:
    nb = json.loads((ROOT / "notebooks" / "solutions" / f"{slug}.ipynb").read_text())
    return [(c.get("id", "?"), "".join(c["source"]) if isinstance(c["source"], list) else c["source"])
            for c in nb["cells"] if c["cell_type"] == "markdown"]


def words(text: str) -> int:
    """Words as a reader meets them: whitespace-separated tokens, an HTML comment not counted."""
    return len(re.sub(r"<!--.*?-->", " ", text, flags=re.S).split())


def exercises(slug: str) -> list[tuple[int, str | None]]:
    return [(int(n), kind) for _, text in _markdown(slug) for n, kind in HEADING.findall(text)]


@pytest.mark.parametrize("slug", [les.slug for les in COURSE])
def test_no_markdown_cell_is_over_the_word_limit(slug):
    long = [(cid, words(text)) for cid, text in _markdown(slug) if words(text) > MAX_WORDS]
    assert not long, f"{slug}: markdown cells over {MAX_WORDS} words (split or shorten them): {long}"


@pytest.mark.parametrize("slug", [les.slug for les in COURSE if les.number != "00"])
def test_every_exercise_says_its_kind_and_each_lesson_has_a_transfer_one(slug):
    found = exercises(slug)
    assert [n for n, _ in found] == list(range(1, len(found) + 1)), f"{slug}: exercises numbered {found}"
    unmarked = [n for n, kind in found if kind not in KINDS]
    assert not unmarked, f"{slug}: exercises {unmarked} need '(warm-up)' or '(transfer)' in their heading"
    assert any(kind == "transfer" for _, kind in found), f"{slug} has no transfer exercise"


def test_the_course_has_enough_transfer_exercises():
    n = sum(kind == "transfer" for les in COURSE if les.number != "00" for _, kind in exercises(les.slug))
    assert n >= MIN_TRANSFER, f"{n} transfer exercises in the course; at least {MIN_TRANSFER} wanted"


def test_the_word_count_counts_words():
    assert words("one two\nthree <!-- not this --> four") == 4
