"""Fuzzing broken scenario files: one error type, one line, naming the file and what is wrong.

Each example takes the default scenario and breaks it in one way (a wrong type,
a value out of range or not finite, an unknown or misspelt key or section,
malformed TOML, a fault with end <= start or on a robot that does not exist,
a path that does not exist or has fewer than two points, a relation between
keys broken) and knows which words the message must contain. The API must
raise :class:`ScenarioError` and nothing else; ``lfteach run`` must print one
line on stderr and exit 2.
"""

from __future__ import annotations

import contextlib
import io
import math
import string
from typing import NamedTuple

from hypothesis import given
from hypothesis import strategies as st
from strategies import DEFAULTS, examples, to_toml

from lfteach.cli import main
from lfteach.scenario import KEY_DOMAINS, MAX_FOLLOWERS, MAX_STEPS, FaultError, ScenarioError, load_scenario

SECTIONS = [s for s in KEY_DOMAINS if s != "faults"]
ALL_KEYS = {k for s in SECTIONS for k in KEY_DOMAINS[s]}
FAULT = {"kind": "gps_outage", "robot": "leader", "start": 1.0, "end": 2.0}


class Broken(NamedTuple):
    """A broken scenario file: its text, an optional CSV beside it, and words its error must contain."""

    text: str
    needles: tuple[str, ...]
    csv: tuple[str, str] | None = None


def _keys(kinds=None):
    pairs = [(s, k) for s in SECTIONS for k, d in KEY_DOMAINS[s].items() if kinds is None or d.kind in kinds]
    return st.sampled_from(pairs)


_WRONG_TYPE = {
    "number": ["fast", True, [1.0], {"a": 1}],
    "integer": [1.5, "3", True, [1], 2.0],
    "bool": [1, "yes", 0.0, [True]],
    "text": [3, 1.5, True, ["circle"]],
    "choice": [3, False, ["input"]],
}


@st.composite
def wrong_types(draw):
    section, key = draw(_keys())
    value = draw(st.sampled_from(_WRONG_TYPE[KEY_DOMAINS[section][key].kind]))
    return Broken(to_toml({section: {key: value}}), (f"[{section}]", key))


@st.composite
def out_of_range(draw):
    section, key = draw(_keys(("number", "integer")))
    d = KEY_DOMAINS[section][key]
    if d.kind == "integer":
        options = [int(d.low) - draw(st.integers(1, 10**6))]
        if math.isfinite(d.high):
            options.append(int(d.high) + draw(st.integers(1, 10**6)))
    else:
        options = []
        if math.isfinite(d.low):
            options.append(d.low - draw(st.floats(1e-9, 1e6)))
            if d.low_open:
                options.append(d.low)
        if math.isfinite(d.high):
            options.append(d.high + draw(st.floats(1e-6, 1e6)))
            if d.high_open:
                options.append(d.high)
        if not options:                       # an unbounded key: nothing is out of range
            options = [math.nan]
    return Broken(to_toml({section: {key: draw(st.sampled_from(options))}}), (f"[{section}]", key))


@st.composite
def non_finite(draw):
    section, key = draw(_keys(("number", "integer")))
    value = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
    return Broken(to_toml({section: {key: value}}), (f"[{section}]", key))


_NAME = st.text(string.ascii_lowercase + "_", min_size=1, max_size=12).filter(str.isidentifier)


def _misspell(draw, word: str) -> str:
    i = draw(st.integers(0, len(word) - 1))
    how = draw(st.sampled_from(["drop", "double", "swap", "upper"]))
    if how == "drop":
        out = word[:i] + word[i + 1:]
    elif how == "double":
        out = word[:i] + word[i] * 2 + word[i + 1:]
    elif how == "swap" and i + 1 < len(word):
        out = word[:i] + word[i + 1] + word[i] + word[i + 2:]
    else:
        out = word[:i] + word[i].upper() + word[i + 1:]
    return out


@st.composite
def unknown_keys(draw):
    section, key = draw(_keys())
    name = _misspell(draw, key) if draw(st.booleans()) else draw(_NAME)
    if name in KEY_DOMAINS[section] or not name:
        name = key + "_x"
    return Broken(to_toml({section: {name: 1.0}}), (f"[{section}]", name, "unknown key"))


@st.composite
def unknown_sections(draw):
    section = draw(st.sampled_from(SECTIONS))
    name = _misspell(draw, section) if draw(st.booleans()) else draw(_NAME)
    if name in KEY_DOMAINS or name in ALL_KEYS or not name or not name.isidentifier():
        name = section + "s"
    return Broken(to_toml({name: {"speed": 1.0}}), (f"[{name}]", "unknown section"))


@st.composite
def keys_outside_their_section(draw):
    section, key = draw(_keys())
    if key in KEY_DOMAINS:                     # pragma: no cover - no key is named like a section
        key = key + "_"
    return Broken(f"{key} = {to_toml({'x': DEFAULTS[section][key]}).split(' = ', 1)[1]}",
                  (key, f"[{section}]"))


_CORRUPTIONS = [
    "[leader\nspeed = 1.0\n",                     # unterminated header
    "[leader]\nspeed = \n",                       # no value
    "[leader]\nspeed = 1.0\nspeed = 1.2\n",       # duplicate key
    "[sensors]\ngps_noise_std = 0..5\n",          # not a number
    '[leader]\npath = "circle\n',                 # unterminated string
    "= 3\n",                                      # no key
    "[leader]\n[leader]\n",                       # a table defined twice
    "[[faults]\nkind = 1\n",                      # unterminated array-of-tables header
    "\x00\n",                                     # a control character
]


@st.composite
def malformed_toml(draw):
    good = to_toml({s: dict(DEFAULTS[s]) for s in draw(st.lists(st.sampled_from(SECTIONS), unique=True))})
    bad = draw(st.sampled_from(_CORRUPTIONS))
    lines = good.splitlines(keepends=True)
    at = draw(st.integers(0, len(lines)))
    return Broken("".join(lines[:at]) + bad + "".join(lines[at:]), ("invalid TOML",))


@st.composite
def bad_faults(draw):
    count = draw(st.integers(0, 4))
    start = draw(st.floats(0.0, 200.0))
    how = draw(st.sampled_from(["end<=start", "no robot", "follower_0", "leader link", "follower gps",
                                "missing key", "unknown key", "negative start", "not a list"]))
    fault, needles = dict(FAULT, start=start, end=start + 1.0), ()
    if how == "end<=start":
        fault["end"] = start - draw(st.floats(0.0, 100.0))
        needles = ("end", "start")
    elif how == "no robot":
        fault["robot"] = f"follower_{count + draw(st.integers(1, 50))}"
        needles = (fault["robot"], "does not exist")
    elif how == "follower_0":
        fault["robot"] = draw(st.sampled_from(["follower_0", "follower_01", "robot", "Leader", "follower_"]))
        needles = ("robot", repr(fault["robot"]))
    elif how == "leader link":
        fault["kind"] = draw(st.sampled_from(["comm_loss", "camera_loss"]))
        needles = (fault["kind"], "leader")
    elif how == "follower gps":
        count = max(count, 1)
        fault["robot"] = "follower_1"
        needles = ("gps_outage", "follower_1", "gps")
    elif how == "missing key":
        gone = draw(st.sampled_from(sorted(FAULT)))
        del fault[gone]
        needles = (gone, "missing key")
    elif how == "unknown key":
        fault["ednd"] = 3.0
        needles = ("ednd", "unknown key")
    elif how == "negative start":
        fault["start"] = -draw(st.floats(1e-6, 100.0))
        needles = ("start", ">= 0")
    else:
        text = f"[followers]\ncount = {count}\n[faults]\nkind = \"gps_outage\"\n"
        return Broken(text, ("faults", "[[faults]]"))
    others = [dict(FAULT, start=float(k), end=k + 0.5) for k in range(draw(st.integers(0, 2)))]
    i = draw(st.integers(0, len(others)))
    faults = [*others[:i], fault, *others[i:]]
    text = to_toml({"followers": {"count": count}, "faults": faults})
    return Broken(text, ("[[faults]]", f"entry {i + 1}", *needles))


@st.composite
def bad_paths(draw):
    how = draw(st.sampled_from(["missing", "one point", "no point", "empty", "not numbers", "off the map"]))
    name = draw(st.sampled_from(["mine.csv", "track.csv", "sub/dir.csv"]))
    text = to_toml({"leader": {"path": name}})
    if how == "missing":
        return Broken(to_toml({"leader": {"path": "no_such_" + name}}), ("[leader] path", "no_such_"))
    content = {
        "one point": "x,y\n10,10\n",
        "no point": "x,y\n",
        "empty": "",
        "not numbers": "x,y\n10,10\nten,12\n",
        "off the map": "x,y\n10,10\n60,10\n",
    }[how]
    return Broken(text, ("[leader] path", name), csv=(name, content))


@st.composite
def broken_relations(draw):
    top = DEFAULTS["robot"]["wheel_radius"] * DEFAULTS["robot"]["max_wheel_speed"]
    how = draw(st.sampled_from(["speed", "max_speed", "distance", "ranges", "steps", "too long", "map",
                                "count"]))
    if how == "speed":
        speed = top * draw(st.floats(1.0001, 100.0))
        return Broken(to_toml({"leader": {"speed": speed}}), ("speed", "top speed"))
    if how == "max_speed":
        return Broken(to_toml({"followers": {"max_speed": top * draw(st.floats(1.0001, 100.0))}}),
                      ("max_speed", "top speed"))
    if how == "distance":
        d = draw(st.one_of(st.floats(1e-3, 0.2), st.floats(30.0, 1e4)))
        return Broken(to_toml({"followers": {"desired_distance": d}}), ("desired_distance", "camera"))
    if how == "ranges":
        lo = draw(st.floats(30.0, 1e4))
        return Broken(to_toml({"sensors": {"camera_min_range": lo}}),
                      ("camera_min_range", "camera_max_range"))
    if how == "steps":
        dt = draw(st.sampled_from([0.1, 0.25, 0.3]))
        n = draw(st.integers(1, 1000))
        frac = draw(st.floats(0.05, 0.95))
        return Broken(to_toml({"simulation": {"dt": dt, "duration": (n + frac) * dt}}),
                      ("duration", "whole number"))
    if how == "too long":
        return Broken(to_toml({"simulation": {"dt": 0.001, "duration": (MAX_STEPS + 1) * 0.001}}),
                      ("duration", "at most"))
    if how == "count":
        return Broken(to_toml({"followers": {"count": MAX_FOLLOWERS + draw(st.integers(1, 100))}}),
                      ("count", "at most"))
    return Broken(to_toml({"simulation": {"map_size": draw(st.floats(1.0, 44.0))},
                           "leader": {"path": "figure_eight.csv"}}), ("path", "map"))


BROKEN = st.one_of(wrong_types(), out_of_range(), non_finite(), unknown_keys(), unknown_sections(),
                   keys_outside_their_section(), malformed_toml(), bad_faults(), bad_paths(),
                   broken_relations())


def _write(folder, broken: Broken):
    f = folder / "broken.toml"
    f.write_text(broken.text, encoding="utf-8")
    if broken.csv is not None:
        csv = folder / broken.csv[0]
        csv.parent.mkdir(parents=True, exist_ok=True)
        csv.write_text(broken.csv[1])
    elif broken.needles and "figure_eight.csv" in broken.text:
        (folder / "figure_eight.csv").write_text("x,y\n5,17.9\n45,32.1\n")
    return f


def _check_message(message: str, file, broken: Broken):
    assert "\n" not in message.strip(), message
    assert "Traceback" not in message
    assert str(file) in message, message
    for needle in broken.needles:
        assert needle in message, (needle, message)


@examples(300)
@given(BROKEN)
def test_a_broken_scenario_file_raises_one_error_naming_file_and_key(tmp_path_factory, broken):
    folder = tmp_path_factory.mktemp("api")
    f = _write(folder, broken)
    try:
        load_scenario(f)
    except ScenarioError as exc:
        # ScenarioError itself, or its one subclass for a fault that does not fit the scenario
        assert type(exc) is ScenarioError or (type(exc) is FaultError and "[[faults]]" in broken.text)
        _check_message(str(exc), f, broken)
    else:
        raise AssertionError(f"accepted a broken file:\n{broken.text}")


@examples(100)
@given(BROKEN)
def test_the_cli_prints_one_line_and_exits_2_for_a_broken_file(tmp_path_factory, broken):
    folder = tmp_path_factory.mktemp("cli")
    f = _write(folder, broken)
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main(["run", str(f), "--out", str(folder / "out"), "--no-plots", "--quiet"])
    assert code == 2
    assert out.getvalue() == ""
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1, err.getvalue()
    _check_message(lines[0], f, broken)
    assert not (folder / "out" / "metrics.json").exists()


_COMMENT = st.text(string.ascii_letters + string.digits + string.punctuation + " \t", max_size=30)
_COMMENTS = st.lists(_COMMENT, max_size=4).map(lambda c: "".join(f"#{x}\n" for x in c))


@examples(30)
@given(st.text(" \t\n", max_size=20) | _COMMENTS)
def test_an_empty_or_comment_only_file_is_the_default_scenario(tmp_path_factory, text):
    f = tmp_path_factory.mktemp("empty") / "empty.toml"
    f.write_text(text)
    assert load_scenario(f).to_dict() == DEFAULTS
