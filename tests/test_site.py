"""The static site (``lfteach site``): pages, links in course order, outputs, and a headless browser's view.

The whole site is built once for the module (every worked notebook executed in a
fresh kernel, about a minute on 2 cores): the page tests, the browser's view and
the check that no page loads anything from the network share it.
"""

from __future__ import annotations

import json
import re
import subprocess
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import urlsplit

import pytest
from browser_util import chromium, loopback_only, require_browser, screenshot_folder
from cli_checks import one_line_error
from offline_checks import remote_loads

from lfteach import site
from lfteach.cli import main
from lfteach.course import COURSE, lesson

#: Every lesson: the scan below covers every worked notebook's outputs.
BUILT = [les.number for les in COURSE]
#: How nbconvert's lab template marks a stderr stream (JupyterLab's red box); test_cli_site_builds_and_reports
#: checks that it still does.
STDERR_OUTPUT = 'data-mime-type="application/vnd.jupyter.stderr"'


class _Links(HTMLParser):
    """Every ``href``/``src`` of a page, and the ``rel`` of each link."""

    def __init__(self):
        super().__init__()
        self.hrefs, self.rels, self.srcs = [], {}, []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "a" and "href" in a:
            self.hrefs.append(a["href"])
            if "rel" in a:
                self.rels.setdefault(a["rel"], []).append(a["href"])
        if tag in ("img", "script") and a.get("src"):
            self.srcs.append(a["src"])


def _links(path: Path) -> _Links:
    parser = _Links()
    parser.feed(path.read_text(encoding="utf-8"))
    return parser


@pytest.fixture(scope="module")
def built(request):
    """The whole site, built by ``site.build_site`` in a process of its own started after collection.

    ``tests/conftest.py`` starts it (``pytest_collection_finish``) so that its minute of
    notebooks runs beside the rest of the suite; here we wait for it and check what it said.
    """
    from conftest import SITE_BUILD

    job = request.config.stash[SITE_BUILD]
    try:
        job["proc"].wait(timeout=900)
    except subprocess.TimeoutExpired:
        job["proc"].kill()
        raise
    job["log"].seek(0)
    lines = job["log"].read().splitlines()
    assert job["proc"].returncode == 0, "\n".join(lines[-30:])
    out = job["out"]
    assert (out / "index.html").is_file()
    assert [line.split()[0] for line in lines] == [site.page_name(lesson(n)) for n in BUILT]
    return out


def test_pages_are_linked_in_course_order(built):
    pages = [lesson(n) for n in BUILT]
    assert sorted(p.name for p in built.glob("*.html")) == sorted(["index.html", *map(site.page_name, pages)])
    for i, les in enumerate(pages):
        links = _links(built / site.page_name(les))
        prev = [site.page_name(pages[i - 1])] * 2 if i > 0 else []
        nxt = [site.page_name(pages[i + 1])] * 2 if i + 1 < len(pages) else []
        assert links.rels.get("prev", []) == prev, les.slug  # above and below the notebook
        assert links.rels.get("next", []) == nxt, les.slug
        assert links.hrefs.count("index.html") == 2
        assert f"notebooks/{les.slug}.ipynb" in links.hrefs


def test_every_internal_link_resolves(built):
    for page in built.glob("*.html"):
        for href in _links(page).hrefs:
            parts = urlsplit(href)
            if parts.scheme or href.startswith("#"):
                continue
            target = built / parts.path
            assert target.is_file(), f"{page.name}: link {href!r} leads nowhere"


def test_index_lists_every_lesson_and_links_the_built_ones(built):
    text = (built / "index.html").read_text(encoding="utf-8")
    rows = re.findall(r"<tr><td>(.*?)</td>", text)
    assert len(rows) == len(COURSE)
    for les, row in zip(COURSE, rows, strict=True):
        assert les.title in row
        linked = f'href="{site.page_name(les)}"' in row
        assert linked == (les.number in BUILT), row
    assert _links(built / "index.html").hrefs == [site.page_name(lesson(n)) for n in BUILT]


def test_the_page_holds_the_executed_outputs(built):
    text = (built / "12-full-simulation.html").read_text(encoding="utf-8")
    source = json.loads((site.SOURCE / "12-full-simulation.ipynb").read_text())
    plots = sum("".join(c["source"]).count("plt.show()") for c in source["cells"] if c["cell_type"] == "code")
    figures = re.findall(r'<img [^>]*src="data:image/png;base64,', text)
    assert plots >= 1 and len(figures) >= plots  # inline figures although CI sets MPLBACKEND=Agg
    assert text.count('<div class="lf-animation">') == 1  # the animation (plotting.animation_html)
    assert text.count("data:image/png;base64,") > len(figures)  # ... its frames in the page
    assert "application/vnd.jupyter.widget-state+json" in text  # ipywidgets' embedded state
    assert text.count('class="lf-widget-snapshot"') == 1  # the widget's figure, offline
    assert "font-awesome" not in text
    assert "Traceback" not in text
    # the downloadable notebook is the source, unexecuted
    assert (built / "notebooks" / "12-full-simulation.ipynb").read_bytes() == (
        site.SOURCE / "12-full-simulation.ipynb"
    ).read_bytes()


@pytest.mark.browser
def test_index_and_a_lesson_in_a_headless_browser(built, request):
    exe = require_browser()
    shots = screenshot_folder(request.config)
    with chromium(exe) as browser:
        context = browser.new_context(viewport={"width": 1200, "height": 900})
        blocked = loopback_only(context)
        page = context.new_page()
        page.goto((built / "index.html").as_uri())
        assert page.locator("table tbody tr").count() == len(COURSE)
        page.screenshot(path=shots / "site-index.png")
        page.get_by_role("link", name="12 The full three-robot simulation").click()
        page.wait_for_load_state("load")
        assert page.url.endswith("/12-full-simulation.html")
        assert page.locator("h1").first.inner_text().startswith("12 · The full three-robot simulation")

        images = page.locator("main img")
        assert images.count() >= 5
        sizes = images.evaluate_all("imgs => imgs.map(i => [i.complete, i.naturalWidth])")
        assert all(done and width > 0 for done, width in sizes), sizes

        player = page.locator(".lf-animation")
        frame = player.locator("img")
        assert frame.count() == 1 and frame.evaluate("i => i.naturalWidth") > 0
        first = frame.get_attribute("src")
        player.get_by_role("button", name="Next frame").click()
        assert frame.get_attribute("src") != first, "the animation's Next frame button does nothing"
        icon = player.get_by_role("button", name="Play", exact=True).locator("i")
        assert icon.evaluate("i => getComputedStyle(i, '::before').content") not in ("none", "normal", "")

        snapshot = page.locator(".lf-widget-snapshot img")
        assert snapshot.count() == 1 and snapshot.evaluate("i => i.naturalWidth") > 0
        snapshot.scroll_into_view_if_needed()
        page.screenshot(path=shots / "site-12-full-simulation.png")

        page.locator("nav.lf-top a[rel=prev]").click()
        page.wait_for_load_state("load")
        assert page.url.endswith("/" + site.page_name(lesson("11b")))   # the lesson before 12
        page.locator("nav.lf-bottom a.lf-index").click()
        assert page.url.endswith("/index.html")
        page.get_by_role("link", name="00 Start here").click()
        page.wait_for_load_state("load")
        assert page.url.endswith("/00-start-here.html")
        assert page.locator("nav.lf-top a[rel=prev]").count() == 0
        context.close()
    assert not blocked, f"the pages asked for remote files (blocked): {blocked}"


def test_no_page_loads_anything_from_the_network_or_shows_a_stderr_box(built):
    """Every page of the whole site: every worked notebook, executed, with its outputs.

    What a page would fetch by itself (``<script src>``, ``<link href>``, ``<img src>``,
    CSS ``url()``...: ``offline_checks.remote_loads``) must all be inside the page. This
    covers the outputs of every solution notebook; the exercise notebooks run the same
    library code (minus the answers) and are executed by nbval, not scanned here. No
    output is a stderr stream either: the monitors' messages are plain lines
    (``lfteach.show_messages``), not red boxes.
    """
    pages = sorted(built.glob("*.html"))
    assert len(pages) == len(COURSE) + 1
    loads = {p.name: remote_loads(p.read_text(encoding="utf-8")) for p in pages}
    assert not any(loads.values()), {name: urls for name, urls in loads.items() if urls}
    stderr = [p.name for p in pages if STDERR_OUTPUT in p.read_text(encoding="utf-8")]
    assert not stderr, f"stderr outputs (red boxes in JupyterLab) in {stderr}"
    full = (built / "12-full-simulation.html").read_text(encoding="utf-8")
    assert "lfteach: follower_1: communication lost at t=" in full  # ... shown as ordinary output
    # offline, a formula reads as its TeX source
    assert r"$$\dot x = v\cos\theta" in (built / "01-kinematics.html").read_text(encoding="utf-8")


def test_build_site_refuses_bad_input(tmp_path):
    with pytest.raises(ValueError, match="'99'"):
        site.build_site(tmp_path / "a", notebooks=["99"])
    with pytest.raises(TypeError, match="list"):
        site.build_site(tmp_path / "a", notebooks="12")
    with pytest.raises(ValueError, match="timeout"):
        site.build_site(tmp_path / "a", timeout=0)
    with pytest.raises(site.SiteError, match=r"00-start-here\.ipynb"):
        site.build_site(tmp_path / "a", notebooks=["00"], source=tmp_path)
    assert not (tmp_path / "a").exists()


def _notebook(path: Path, code: str) -> None:
    cell = {"id": "c0", "cell_type": "code", "execution_count": None, "metadata": {}, "outputs": []}
    cell["source"] = code
    nb = {
        "cells": [cell],
        "metadata": {"kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"}},
        "nbformat": 4,
        "nbformat_minor": 5,
    }
    path.write_text(json.dumps(nb))


def test_a_failing_notebook_is_named_with_its_error(tmp_path):
    _notebook(tmp_path / "00-start-here.ipynb", "1 / 0")
    with pytest.raises(site.SiteError, match=r"00-start-here\.ipynb: a cell failed: ZeroDivisionError"):
        site.build_site(tmp_path / "out", notebooks=["00"], source=tmp_path)
    (tmp_path / "00-start-here.ipynb").write_text("{not json")
    with pytest.raises(site.SiteError, match=r"00-start-here\.ipynb: cannot read"):
        site.build_site(tmp_path / "out", notebooks=["00"], source=tmp_path)


def test_cli_site_builds_and_reports(tmp_path, capsys):
    code = "import sys\nprint('hello from the course')\nsys.stderr.write('a red box')"
    _notebook(tmp_path / "00-start-here.ipynb", code)
    out = tmp_path / "site"
    assert main(["site", "--out", str(out), "--notebooks", "00", "--source", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    assert str(out / "index.html") in captured.out
    assert "00-start-here.html" in captured.err
    page = (out / "00-start-here.html").read_text(encoding="utf-8")
    assert "hello from the course" in page
    assert page.count(STDERR_OUTPUT) == 1  # how the scan above recognises a stderr output
    assert (out / "index.html").read_text(encoding="utf-8").count("(not built)") == len(COURSE) - 1


def test_cli_site_errors_are_one_line(tmp_path, capsys, monkeypatch):
    a_file = tmp_path / "file"
    a_file.write_text("")
    assert main(["site", "--out", str(a_file / "sub")]) == 2
    one_line_error(capsys, "--out", "cannot write into the folder")
    assert main(["site", "--out", str(a_file)]) == 2
    one_line_error(capsys, "--out", str(a_file))
    assert main(["site", "--out", str(tmp_path / "s"), "--notebooks", "99"]) == 2
    one_line_error(capsys, "--notebooks", "'99'")
    assert not (tmp_path / "s").exists()
    assert main(["site", "--out", str(tmp_path / "s"), "--source", str(tmp_path / "missing")]) == 2
    one_line_error(capsys, "missing", "no such folder")
    monkeypatch.setattr(site, "SOURCE", tmp_path / "no-course")  # an installation without the repository
    assert main(["site", "--out", str(tmp_path / "s")]) == 2
    one_line_error(capsys, "no-course", "reinstall")
    _notebook(tmp_path / "00-start-here.ipynb", "raise RuntimeError('broken on purpose')")
    assert main(["site", "--out", str(tmp_path / "s"), "--notebooks", "00", "--source", str(tmp_path)]) == 2
    one_line_error(capsys, "00-start-here.ipynb", "RuntimeError", "broken on purpose")


def test_the_site_kernel_client_waits_in_slices_and_still_gets_every_message():
    """The site's kernel client (``site._kernel_manager_class``) looks at the socket every 0.25 s.

    A reply that arrives during a long wait is returned at once, a wait with nothing to get
    still ends after its whole timeout with ``Empty``, and the wait is cut into slices (so a
    missed wake-up of the socket costs at most one slice, not the cell's whole timeout).
    """
    import asyncio
    import time
    from queue import Empty

    import zmq
    import zmq.asyncio
    from jupyter_client.session import Session

    channel_class = site._kernel_manager_class()().client_factory.shell_channel_class.default_value
    session = Session(key=b"")
    sync_ctx, async_ctx = zmq.Context(), zmq.asyncio.Context()
    sender, receiver = sync_ctx.socket(zmq.PAIR), async_ctx.socket(zmq.PAIR)
    port = receiver.bind_to_random_port("tcp://127.0.0.1")
    sender.connect(f"tcp://127.0.0.1:{port}")
    slices = []

    base = channel_class.__mro__[1]                 # jupyter_client's AsyncZMQSocketChannel
    original = base.get_msg

    async def counting(self, timeout=None):
        slices.append(timeout)
        return await original(self, timeout)

    async def scenario():
        channel = channel_class(receiver, session)
        start = time.monotonic()
        with pytest.raises(Empty):
            await channel.get_msg(timeout=1.0)
        waited = time.monotonic() - start
        n_empty = len(slices)
        loop = asyncio.get_running_loop()
        loop.call_later(0.6, lambda: session.send(sender, "execute_reply", content={"status": "ok"}))
        start = time.monotonic()
        msg = await channel.get_msg(timeout=30.0)
        return waited, n_empty, msg, time.monotonic() - start

    base.get_msg = counting
    try:
        waited, n_empty, msg, took = asyncio.run(scenario())
    finally:
        base.get_msg = original
        sender.close(0)
        receiver.close(0)
        sync_ctx.term()
        async_ctx.term()
    assert 1.0 <= waited < 2.0 and n_empty >= 4 and max(slices) <= site.POLL_INTERVAL + 1e-9
    assert msg["header"]["msg_type"] == "execute_reply" and took < 5.0
