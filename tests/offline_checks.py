"""What a page or a notebook output would load from the network: ``remote_loads(html)``.

A reference counts when the browser fetches it by itself, without the reader
clicking anything: ``<script src>``, ``<link href>`` (stylesheets, icons,
preloads), ``<img src>``/``srcset``, ``<iframe>``, ``<source>``, ``<video>``/``<audio>``,
``<embed>``/``<object>``, and CSS ``url(...)`` and ``@import`` in ``<style>``
elements and ``style`` attributes. Remote means ``http://``, ``https://`` or a
protocol-relative ``//host`` address. Links a reader follows (``<a href>``) do
not count.

>>> remote_loads('<script src="https://cdn.example/x.js"></script><a href="https://example.org">doc</a>')
['<script src>: https://cdn.example/x.js']
>>> remote_loads('<style>@font-face { src: url("//fonts.example/a.woff"); }</style>')
['CSS url(): //fonts.example/a.woff']
>>> remote_loads('<img src="data:image/png;base64,AAAA">')
[]
"""

from __future__ import annotations

import re
from html.parser import HTMLParser

REMOTE = re.compile(r"^\s*(?:https?:)?//", re.IGNORECASE)
CSS_URL = re.compile(r"""url\(\s*["']?([^"')\s]+)|@import\s+["']([^"']+)""", re.IGNORECASE)

#: (tag, attribute) pairs whose address the browser loads on its own.
LOADING = {
    ("script", "src"), ("link", "href"), ("img", "src"), ("img", "srcset"), ("iframe", "src"),
    ("source", "src"), ("source", "srcset"), ("video", "src"), ("video", "poster"), ("audio", "src"),
    ("embed", "src"), ("object", "data"), ("input", "src"), ("track", "src"),
}  # fmt: skip


def _css_urls(text: str) -> list[str]:
    return [a or b for a, b in CSS_URL.findall(text)]


class _Loads(HTMLParser):
    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.found: list[str] = []
        self._in_style = False

    def handle_starttag(self, tag, attrs):
        for name, value in attrs:
            if value is None:
                continue
            if (tag, name) in LOADING:
                urls = [u.split()[0] for u in value.split(",") if u.strip()] if name == "srcset" else [value]
                self.found += [f"<{tag} {name}>: {u.strip()}" for u in urls if REMOTE.match(u)]
            if name == "style":
                self.found += [f"CSS url(): {u}" for u in _css_urls(value) if REMOTE.match(u)]
        self._in_style = tag == "style"

    def handle_endtag(self, tag):
        self._in_style = False

    def handle_data(self, data):
        if self._in_style:
            self.found += [f"CSS url(): {u}" for u in _css_urls(data) if REMOTE.match(u)]


def remote_loads(html: str) -> list[str]:
    """Every address in ``html`` that a browser would fetch from another host by itself."""
    parser = _Loads()
    parser.feed(html)
    parser.close()
    return parser.found
