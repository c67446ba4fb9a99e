"""The course as a static HTML site: every notebook executed, one page each, an index with the map.

``lfteach site --out DIR`` (or :func:`build_site`) runs each worked notebook of
``notebooks/solutions/`` in a fresh kernel (nbclient) and writes:

* ``index.html``: the course map (:data:`lfteach.course.COURSE`), one row per
  notebook, linking to its page;
* ``NN-slug.html``: the notebook with its outputs (figures, tables, animations),
  with index / previous / next links above and below it, in course order;
* ``notebooks/NN-slug.ipynb``: the notebook itself, to download and run.

The pages load nothing from the network: the styles are inlined, every figure
and animation frame is embedded in the page, and the animation player draws its
button icons itself (:func:`lfteach.plotting.offline_player`). The scripts that
nbconvert's template would fetch from a CDN are left out: MathJax (the few
display formulas show as their TeX source, ``$$...$$``), require.js with the
ipywidgets HTML manager (each widget shows instead the figure it drew at its
default values, taken from the widget state that nbclient saves; a static page
cannot recompute, so moving a slider needs the kernel and the page says to open
the notebook in JupyterLab), and mermaid (the course draws no diagrams).

Examples
--------
>>> [page_name(les) for les in COURSE[:2]]
['00-start-here.html', '01-kinematics.html']
"""

from __future__ import annotations

import html
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from lfteach._coursefiles import PACKAGED
from lfteach.course import COURSE, Lesson, lesson
from lfteach.coursefolder import course_source

__all__ = ["SOURCE", "SiteError", "build_site", "page_name"]



def _installed_solutions() -> Path:
    """The worked notebooks this installation carries: a clone's ``notebooks/solutions/``, or the wheel's."""
    try:
        return course_source().folder("solutions")
    except FileNotFoundError:  # an installation without the course: build_site says so
        return Path(__file__).resolve().parent / PACKAGED / "solutions"


#: The worked notebooks: the clone's ``notebooks/solutions/``, or the copy inside an installed wheel.
SOURCE = _installed_solutions()

WIDGET_STATE = "application/vnd.jupyter.widget-state+json"
WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"

_CSS = """
.lf-nav { display: flex; gap: 1.5em; align-items: baseline; flex-wrap: wrap; max-width: 1100px;
  margin: 0.5em auto; padding: 0.6em 1em; border-bottom: 1px solid #ccc; font-family: sans-serif; }
.lf-nav.lf-bottom { border-top: 1px solid #ccc; border-bottom: none; margin-top: 2em; }
.lf-nav .lf-next { margin-left: auto; }
.lf-nav a { text-decoration: none; }
.lf-widget { flex: 1 1 auto; min-width: 0; }
.lf-widget-snapshot { border-left: 3px solid #9ab; padding-left: 0.8em; }
.lf-widget-snapshot img { max-width: 100%; }
.lf-widget-snapshot p { font-style: italic; color: #555; margin: 0.3em 0; }
"""

# the blocks of nbconvert's lab template that load scripts from a CDN, emptied: nothing from the network
_TEMPLATE = """{%- extends 'lab/index.html.j2' -%}
{%- block html_head_js_requirejs -%}{%- endblock html_head_js_requirejs -%}
{% block jupyter_widgets %}{% endblock jupyter_widgets %}
{%- block html_head_js_mathjax -%}{%- endblock html_head_js_mathjax -%}
{%- block html_head_js_mermaidjs -%}{%- endblock html_head_js_mermaidjs -%}
{% block extra_css %}<style type="text/css">{{ resources.lfteach.css }}</style>{% endblock extra_css %}
{%- block body_header -%}{{ super() }}{{ resources.lfteach.nav_top }}{%- endblock body_header -%}
{% block body_footer %}{{ resources.lfteach.nav_bottom }}{{ super() }}{% endblock body_footer %}
{%- block data_widget_view scoped -%}
<div class="lf-widget">
{{ super() }}
{%- if output.metadata.lfteach_snapshot %}
<div class="lf-widget-snapshot">
<p>The widget at its default values. Its controls need a running kernel: open the notebook in
JupyterLab (<code>lfteach lab</code>) to move them.</p>
{%- for png in output.metadata.lfteach_snapshot %}
<img src="data:image/png;base64,{{ png }}" alt="the widget's figure">
{%- endfor %}
</div>
{%- endif %}
</div>
{%- endblock data_widget_view -%}
"""


class SiteError(ValueError):
    """A notebook that cannot be read or executed, or a source folder without the course."""


def page_name(les: Lesson) -> str:
    """File name of a lesson's page, ``"NN-slug.html"``."""
    return f"{les.slug}.html"


def _lessons(notebooks: Iterable[str] | None) -> list[Lesson]:
    if notebooks is None:
        return list(COURSE)
    if isinstance(notebooks, str):
        raise TypeError("notebooks must be a list of lesson numbers or slugs, not one string")
    wanted = {lesson(n).slug for n in notebooks}  # ValueError naming a bad entry
    return [les for les in COURSE if les.slug in wanted]  # course order, no repeats


def _snapshot(state: dict, model_id: str) -> list[str]:
    """PNG figures (base64) in the Output widgets under ``model_id``, depth first."""
    model = state.get(model_id)
    if model is None:
        return []
    found = []
    if model.get("model_name") == "OutputModel":
        for out in model["state"].get("outputs", []):
            png = out.get("data", {}).get("image/png")
            if png:
                found.append(png.replace("\n", ""))
    for child in model["state"].get("children", []):
        if isinstance(child, str) and child.startswith("IPY_MODEL_"):
            found += _snapshot(state, child.removeprefix("IPY_MODEL_"))
    return found


def _prepare_outputs(nb) -> None:
    """Attach each widget's figures to its output (the offline fallback); the player drawn offline."""
    from lfteach.plotting import offline_player

    state = nb.metadata.get("widgets", {}).get(WIDGET_STATE, {}).get("state", {})
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            data = out.get("data", {})
            if WIDGET_VIEW in data:
                figures = _snapshot(state, data[WIDGET_VIEW]["model_id"])
                out.setdefault("metadata", {})["lfteach_snapshot"] = figures
            if "text/html" in data:
                data["text/html"] = offline_player(data["text/html"])


#: Longest a wait for one kernel message sleeps before it looks at the socket again, s.
POLL_INTERVAL = 0.25


def _kernel_manager_class():
    """A kernel manager whose client never sleeps through a message that has arrived.

    nbclient waits for a cell's reply with one ``get_msg(timeout)`` on the shell
    channel, the whole cell timeout at once. Seen here (2 cores, ipykernel 7.4,
    pyzmq 27.3, jupyter_client 8.10, nbclient 0.11, under load): now and then the
    socket's wake-up is missed, and the wait sleeps the whole timeout although
    the reply came long before; the cell then completes "normally" at exactly the
    timeout (12 s of notebook took 123 s with ``timeout=120``; 2 stalls in 8 runs
    of one notebook beside two busy processes, none in 8 with this client). So
    each wait here is cut into slices of :data:`POLL_INTERVAL` that look at the
    socket again; the total timeout is unchanged. Built only from the documented
    extension points: ``NotebookClient.kernel_manager_class``, the manager's
    ``client_factory``, the client's ``*_channel_class`` and the channel's
    ``get_msg``. (jupyter_client and traitlets come with nbclient. Where their
    classes are not where jupyter_client 8 keeps them, this returns None and
    nbclient's own kernel manager is used.)
    """
    from queue import Empty

    try:
        from jupyter_client.asynchronous.client import AsyncKernelClient
        from jupyter_client.channels import AsyncZMQSocketChannel
        from jupyter_client.manager import AsyncKernelManager
        from traitlets import Type
    except ImportError:  # pragma: no cover - a jupyter_client older than the stack allows today
        return None

    class SlicedChannel(AsyncZMQSocketChannel):
        async def get_msg(self, timeout=None):
            deadline = None if timeout is None else time.monotonic() + timeout
            while True:
                left = POLL_INTERVAL if deadline is None else deadline - time.monotonic()
                try:
                    return await super().get_msg(timeout=max(0.0, min(POLL_INTERVAL, left)))
                except Empty:
                    if deadline is not None and time.monotonic() >= deadline:
                        raise

    class SlicedClient(AsyncKernelClient):
        shell_channel_class = Type(SlicedChannel)
        iopub_channel_class = Type(SlicedChannel)
        control_channel_class = Type(SlicedChannel)

    class SlicedKernelManager(AsyncKernelManager):
        client_factory = Type(SlicedClient)

    return SlicedKernelManager


def _execute(path: Path, timeout: float):
    """The notebook at ``path``, executed in a fresh kernel with the widget state stored."""
    import nbformat
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError, CellTimeoutError, DeadKernelError

    try:
        nb = nbformat.read(path, as_version=4)
    except (OSError, ValueError) as exc:  # nbformat's read errors are ValueErrors
        raise SiteError(f"{path}: cannot read the notebook ({exc})") from None
    # the kernel draws inline whatever the caller's MPLBACKEND (CI sets Agg)
    env = dict(os.environ, MPLBACKEND="module://matplotlib_inline.backend_inline")
    sliced = _kernel_manager_class()
    client = NotebookClient(
        nb,
        **({"kernel_manager_class": sliced} if sliced is not None else {}),
        timeout=timeout,
        kernel_name="python3",
        store_widget_state=True,
        resources={"metadata": {"path": str(path.parent)}},
    )
    with tempfile.TemporaryFile() as kernel_log:  # the kernel's own chatter, shown only on failure
        try:
            client.execute(env=env, stderr=kernel_log)
        except CellExecutionError as exc:
            raise SiteError(f"{path.name}: a cell failed: {exc.ename}: {exc.evalue}") from None
        except CellTimeoutError:
            raise SiteError(f"{path.name}: a cell ran longer than the timeout ({timeout:g} s)") from None
        except DeadKernelError:
            kernel_log.seek(0)
            tail = kernel_log.read().decode(errors="replace").strip().splitlines()[-1:]
            raise SiteError(f"{path.name}: the kernel died {' '.join(tail)}") from None
    return nb


def _link(les: Lesson | None, rel: str, arrow: str) -> str:
    if les is None:
        return f'<span class="lf-{rel}"></span>'
    text = f"{les.number} {html.escape(les.title)}"
    text = f"{arrow} {text}" if rel == "prev" else f"{text} {arrow}"
    return f'<a class="lf-{rel}" rel="{rel}" href="{page_name(les)}">{text}</a>'


def _nav(les: Lesson, prev: Lesson | None, nxt: Lesson | None, where: str) -> str:
    return (
        f'<nav class="lf-nav lf-{where}"><a class="lf-index" href="index.html">Course map</a>'
        f"{_link(prev, 'prev', '←')}"
        f'<a class="lf-notebook" href="notebooks/{les.slug}.ipynb" download>Download the notebook</a>'
        f"{_link(nxt, 'next', '→')}</nav>"
    )


def _exporter():
    from jinja2 import DictLoader
    from nbconvert import HTMLExporter

    return HTMLExporter(
        template_name="lab",
        template_file="lfteach_site.html.j2",
        extra_loaders=[DictLoader({"lfteach_site.html.j2": _TEMPLATE})],
        embed_images=True,
    )


def _index_html(built: list[Lesson]) -> str:
    names = {les.slug for les in built}
    rows = []
    for les in COURSE:
        title = f"{les.number} {html.escape(les.title)}"
        cell = f'<a href="{page_name(les)}">{title}</a>' if les.slug in names else f"{title} (not built)"
        modules = ", ".join(f"<code>{html.escape(m)}</code>" for m in les.modules) or "—"
        rows.append(
            f"<tr><td>{cell}</td><td>{html.escape(les.idea)}</td><td>{html.escape(les.paper)}</td>"
            f"<td>{modules}</td></tr>"
        )
    body = "\n".join(rows)
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1.0">
<title>lfteach: the course</title>
<style>
body {{ font-family: sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em; line-height: 1.45; }}
table {{ border-collapse: collapse; width: 100%; }}
th, td {{ border-bottom: 1px solid #ddd; padding: 0.45em 0.6em; text-align: left; vertical-align: top; }}
th {{ background: #f3f3f3; }}
a {{ text-decoration: none; }}
</style>
</head>
<body>
<h1>lfteach: multi-robot state estimation, one idea at a time</h1>
<p>A leader drives a path with pure pursuit, followers keep their distance with PID control, and
every robot estimates its pose with an Extended Kalman Filter fed by GPS, wheel encoders and a
camera, through GPS outages and lost radio links. Each notebook below teaches one idea, in the
paper's order. These pages show the worked notebooks with their outputs; to change a value or move
a slider, open the notebook in JupyterLab (<code>lfteach lab</code>, or download it from its page).</p>
<table>
<thead><tr><th>notebook</th><th>idea</th><th>paper</th><th>introduces</th></tr></thead>
<tbody>
{body}
</tbody>
</table>
<p>Built with <code>lfteach site</code>.</p>
</body>
</html>
"""


def build_site(
    out: str | os.PathLike,
    *,
    notebooks: Iterable[str] | None = None,
    source: str | os.PathLike | None = None,
    timeout: float = 600.0,
    progress: Callable[[str], None] | None = None,
) -> Path:
    """Execute the course's notebooks and write the static site into ``out``.

    Parameters
    ----------
    out : path
        Folder to write into (created if missing; existing pages are replaced).
    notebooks : list of str, optional
        Lesson numbers or slugs (``["00", "12-full-simulation"]``) to build; default all of
        :data:`lfteach.course.COURSE`. Pages are linked in course order; the index lists
        every lesson and links the built ones.
    source : path, optional
        Folder holding ``NN-slug.ipynb`` (default :data:`SOURCE`, the installed course's
        worked notebooks).
    timeout : float, optional
        Longest a single cell may run, s.
    progress : callable, optional
        Called with a short line (``"12-full-simulation.html (4.8 s)"``) after each page.

    Returns
    -------
    Path
        ``out / "index.html"``.

    Raises
    ------
    SiteError
        A notebook is missing, unreadable, or fails (naming the notebook and the error).
    ValueError
        An entry of ``notebooks`` is not a lesson (naming it), or ``timeout`` is not > 0.
    """
    if not timeout > 0:
        raise ValueError(f"timeout must be > 0 s, got {timeout!r}")
    built = _lessons(notebooks)
    folder = Path(source) if source is not None else SOURCE
    if not folder.is_dir():
        raise SiteError(
            f"source {folder}: no such folder (the course notebooks come with lfteach: reinstall it from "
            "a wheel, `pip install lfteach`, or from a clone of the repository, `pip install -e .`)"
        )
    paths = [folder / f"{les.slug}.ipynb" for les in built]
    missing = [p for p in paths if not p.is_file()]
    if missing:
        raise SiteError(f"source {folder}: no {', '.join(p.name for p in missing)}")
    out = Path(out)
    (out / "notebooks").mkdir(parents=True, exist_ok=True)
    exporter = _exporter()
    for i, (les, path) in enumerate(zip(built, paths, strict=True)):
        start = time.perf_counter()
        nb = _execute(path, timeout)
        _prepare_outputs(nb)
        prev = built[i - 1] if i > 0 else None
        nxt = built[i + 1] if i + 1 < len(built) else None
        resources = {
            "metadata": {"name": f"{les.number} · {les.title}"},
            "lfteach": {
                "css": _CSS,
                "nav_top": _nav(les, prev, nxt, "top"),
                "nav_bottom": _nav(les, prev, nxt, "bottom"),
            },
        }
        body, _ = exporter.from_notebook_node(nb, resources=resources)
        (out / page_name(les)).write_text(body, encoding="utf-8")
        shutil.copyfile(path, out / "notebooks" / path.name)
        if progress is not None:
            progress(f"{page_name(les)} ({time.perf_counter() - start:.1f} s)")
    index = out / "index.html"
    index.write_text(_index_html(built), encoding="utf-8")
    return index

