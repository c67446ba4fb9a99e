"""The course as a learner meets it: JupyterLab in a real (headless) browser.

nbval runs every notebook's code, but it cannot see the front end: a widget
extension that is missing or mismatched ("Error displaying widget"), a slider
that redraws nothing, a figure that never appears. These tests start
``jupyter lab`` from this environment on 127.0.0.1 (a random token, a free port,
throwaway config and runtime folders), open notebooks in Chromium, run all cells
from the Run menu as a learner would, and check what is on the page:

* every code cell ran and the saved notebook holds no error output, and no stderr
  stream either (JupyterLab's red box: the monitors' messages are plain lines);
* no "Error displaying widget" or "Loading widget..." is left;
* every widget shows its figure, and moving its first slider one step with the
  keyboard changes the figure (its screenshot before and after differ);
* every animation shows a frame, and its "Next frame" button changes it;
* the kernel is still alive at the end, and nothing but 127.0.0.1 was contacted (a
  request to any other host is blocked, and fails the test).

The page is read through ARIA roles (menu items, sliders, buttons), JupyterLab's
``jp-*`` classes (its documented styling surface: panel, code cell, prompt, output)
and lfteach's own classes (``lf-interactive``, ``lf-interactive-figure``,
``lf-animation``), never the internals of Lumino, noUiSlider or matplotlib's player.

A screenshot of each notebook (at its first widget, after the slider moved) goes to
``$LFTEACH_SCREENSHOTS`` or ``build/screenshots/`` (``NN-slug-FAILED.png`` when a check
fails: the page at that moment); the terminal summary names the folder.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import time
import urllib.error

import pytest
from browser_util import ROOT, JupyterLab, chromium, loopback_only, require_browser, screenshot_folder

pytestmark = pytest.mark.browser

#: The full simulation plus two quick widget notebooks (one with a toggle among its controls).
NOTEBOOKS = ["03-ekf-prediction", "08-pid-distance-keeping", "12-full-simulation"]
SOLUTIONS = ROOT / "notebooks" / "solutions"
VIEWPORT = {"width": 1280, "height": 1000}
TIMEOUT_MS = 60_000


@pytest.fixture(scope="module")
def chromium_path():
    return require_browser()


@pytest.fixture(scope="module")
def lab(chromium_path, tmp_path_factory):
    """A JupyterLab server on a copy of the notebooks; stopped at the end, whatever happened."""
    home = tmp_path_factory.mktemp("jupyter")
    root = home / "notebooks"
    root.mkdir()
    for slug in NOTEBOOKS:
        shutil.copy(SOLUTIONS / f"{slug}.ipynb", root)
    server = JupyterLab(root, home)
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture(scope="module")
def browser(chromium_path):
    with chromium(chromium_path) as b:
        yield b


@pytest.fixture(scope="module")
def screenshots(request):
    return screenshot_folder(request.config)


def _code_cells(slug: str) -> list[str]:
    nb = json.loads((SOLUTIONS / f"{slug}.ipynb").read_text())
    return ["".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code"]


def _wait(page, predicate, what: str, timeout_ms: int = TIMEOUT_MS, step_ms: int = 200):
    """Poll ``predicate()`` while Playwright keeps serving the page (never ``time.sleep``:
    the sync API handles the page's routed requests only while it is called)."""
    deadline = time.monotonic() + timeout_ms / 1000
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        page.wait_for_timeout(step_ms)
    raise AssertionError(f"timed out after {timeout_ms / 1000:g} s waiting for {what}")


def _kernel_state(lab, name):
    session = lab.session(name)
    return session and session["kernel"]["execution_state"]


def _menu(page, menu: str, item: str):
    """Click ``menu`` in the menu bar, then its entry ``item`` (its label, without the shortcut)."""
    page.get_by_role("menuitem", name=menu, exact=True).click()
    # the entry's role varies (menuitem, menuitemcheckbox) and its name carries the shortcut: its label
    page.get_by_role("menu").get_by_text(item, exact=True).first.click()


_ALL_RAN = """([panel, n]) => {
    const prompts = [...panel.querySelectorAll('.jp-CodeCell .jp-InputPrompt')];
    return prompts.length === n && prompts.every(p => /^\\[\\d+\\]:$/.test(p.textContent.trim()));
}"""


def _save(page, lab, name, attempts: int = 3):
    """File > Save Notebook until the server holds every cell's output. On a busy machine the first
    click on the menu can be lost (the menu opens while the panel is still re-rendering outputs, as
    seen once in CI with notebook 12): so click again, ``attempts`` times in all, within the timeout."""
    for attempt in range(attempts):
        _menu(page, "File", "Save Notebook")
        try:
            return _wait(page, lambda: _all_saved(lab, name), f"saving {name}",
                         timeout_ms=TIMEOUT_MS // attempts)
        except AssertionError:
            if attempt == attempts - 1:
                raise
            page.keyboard.press("Escape")        # close a menu left open by a lost click


def _saved_outputs(lab, name):
    """The saved notebook's code cells, or None while the server is still writing the file (a read
    of a half-written notebook is answered with 500, or with 400 "Unreadable Notebook" when what is
    on disk so far does not parse, and with 404 in the instant the new file replaces the old one:
    seen once in CI with notebook 12, the largest)."""
    try:
        model = lab.api(f"/api/contents/{name}?content=1")["content"]
    except urllib.error.HTTPError as exc:
        if exc.code in (400, 404, 500):
            return None
        raise
    return [c for c in model["cells"] if c["cell_type"] == "code"]


def _all_saved(lab, name) -> bool:
    cells = _saved_outputs(lab, name)
    return bool(cells) and all(c["execution_count"] for c in cells)


def _snapshot(locator) -> bytes | None:
    """A screenshot of the element, or None while it is being replaced (a redraw swaps the <img>)."""
    from playwright.sync_api import Error as PlaywrightError

    try:
        return locator.screenshot(timeout=5_000)
    except PlaywrightError:
        return None


def _changes_after(page, locator, act, what: str):
    """Screenshot the element ``locator`` finds, run ``act()``, wait until its screenshot differs."""
    locator.scroll_into_view_if_needed()
    before = _snapshot(locator)
    assert before, f"no screenshot of {locator}"
    act()
    _wait(page, lambda: _snapshot(locator) not in (None, before), what)


@pytest.mark.parametrize("slug", NOTEBOOKS)
def test_notebook_works_in_jupyterlab(slug, lab, browser, screenshots, record_property):
    name = f"{slug}.ipynb"
    sources = _code_cells(slug)
    n_widgets = sum(src.count("interactive_figure(") for src in sources)
    context = browser.new_context(viewport=VIEWPORT)
    blocked = loopback_only(context)
    page = context.new_page()
    try:
        page.set_default_timeout(TIMEOUT_MS)
        page.goto(lab.url(name, workspace=slug))
        panel = page.locator(".jp-NotebookPanel:visible")
        panel.wait_for()
        _wait(page, lambda: _kernel_state(lab, name) == "idle", f"{name}'s kernel to start")

        _menu(page, "Run", "Run All Cells")
        handle = panel.element_handle()
        _wait(page, lambda: page.evaluate(_ALL_RAN, [handle, len(sources)]), f"every cell of {name} to run")
        _wait(page, lambda: _kernel_state(lab, name) == "idle", f"{name}'s kernel to finish")

        # every cell finished without an error
        text = panel.inner_text()
        assert "Traceback (most recent call last)" not in text, f"{name}: an error is shown"
        _save(page, lab, name)
        saved = _saved_outputs(lab, name) or []
        errors = [o for c in saved for o in c["outputs"] if o["output_type"] == "error"]
        assert not errors, f"{name}: error outputs {[(e['ename'], e['evalue']) for e in errors]}"
        outputs = [o for c in saved for o in c["outputs"]]
        stderr = [o for o in outputs if o["output_type"] == "stream" and o["name"] == "stderr"]
        record_property("stderr_outputs", len(stderr))
        assert not stderr, f"{name}: {len(stderr)} stderr output(s), red boxes: {[o['text'] for o in stderr]}"

        # widgets: rendered by the front end (asynchronously, after the kernel is idle), each with its figure
        boxes = panel.locator(".lf-interactive")
        assert n_widgets >= 1, f"{name} has no widget to drive"
        loading, failed = page.get_by_text("Loading widget"), page.get_by_text("Error displaying widget")
        _wait(page, lambda: boxes.count() == n_widgets or failed.count(), f"{name}'s {n_widgets} widget(s)")
        _wait(page, lambda: loading.count() == 0, "the widgets to finish loading")
        assert failed.count() == 0, f"{name}: a widget failed to display"
        assert boxes.count() == n_widgets, (name, n_widgets, boxes.count())
        for i in range(n_widgets):
            box = boxes.nth(i)
            figure = box.locator(".lf-interactive-figure img")
            _wait(page, lambda figure=figure: figure.count() == 1, f"{name}: widget {i}'s figure")
            assert figure.evaluate("img => img.naturalWidth") > 0, f"{name}: widget {i}'s figure is empty"
            knob = box.get_by_role("slider").first
            value = knob.get_attribute("aria-valuenow")

            def nudge(knob=knob):
                knob.focus()
                page.keyboard.press("ArrowRight")

            _changes_after(page, figure, nudge, f"{name}: widget {i}'s figure to change")
            assert knob.get_attribute("aria-valuenow") != value, f"{name}: widget {i}'s slider did not move"
            assert failed.count() == 0

        # animations (matplotlib's JavaScript player): a frame shown, "Next frame" shows another, icons drawn
        players = panel.locator(".lf-animation")
        n_animations = sum(src.count("animation_html(") for src in sources)
        _wait(page, lambda: players.count() == n_animations, f"{name}'s {n_animations} animation(s)")
        for i in range(n_animations):
            player = players.nth(i)
            frame = player.locator("img")
            assert frame.evaluate("img => img.naturalWidth") > 0, f"{name}: animation {i} shows no frame"
            icon = player.get_by_role("button", name="Play", exact=True).locator("i")
            drawn = icon.evaluate("i => getComputedStyle(i, '::before').content")
            assert drawn not in ("none", "normal", ""), f"{name}: animation {i}'s Play button has no icon"
            button = player.get_by_role("button", name="Next frame")
            src = frame.get_attribute("src")
            button.click()
            _wait(page, lambda frame=frame, src=src: frame.get_attribute("src") != src, "the next frame")

        # what a learner sees, at the first widget
        boxes.first.scroll_into_view_if_needed()
        shot = screenshots / f"{slug}.png"
        page.screenshot(path=shot)
        record_property("screenshot", str(shot))

        state = _kernel_state(lab, name)
        assert state == "idle", f"{name}: the kernel is {state!r} at the end"
        assert not blocked, f"{name}: requests to other hosts were attempted (and blocked): {blocked}"
    except BaseException:
        with contextlib.suppress(Exception):  # the page as it was when the test failed, for a person
            page.screenshot(path=screenshots / f"{slug}-FAILED.png")
        raise
    finally:
        context.close()
        session = lab.session(name)
        if session:  # free the CPU for the next notebook
            lab.api(f"/api/sessions/{session['id']}", method="DELETE")
