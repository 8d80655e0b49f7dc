"""The built documentation site, as its HTML reaches a reader.

README's docs command builds the site into ``docs/_build/html`` and then runs
this file; README's test command runs before any build, so there these tests
skip (one reason, printed by ``-ra``), as they do on a site older than its
sources (a checkout's old build is not checked in place of the new one).  The HTML is read with the standard
library's parser and checked for what a reader sees first:

- the header: at most 6 top-level links of at most 30 characters each, and
  short enough together to stay on one row of a 1280 px window (70
  characters: the five sections take 49 and fill 410 of the ~680 px the
  theme gives the header's links at 1280 px, measured on the screenshots of
  ``python -m ctrlbounds.devtools.screenshots``);
- no raw TeX (``\\(`` or ``$``) in any page's ``<title>`` (a browser's tab
  and bookmarks show it unrendered) nor in any navigation link: header,
  sidebar, breadcrumbs, previous/next.  The page's own table of contents is
  left out: it repeats the page's headings, typeset by MathJax as the text is;
- MathJax is loaded from the site itself (a reader without network still
  sees the formulas);
- every tutorial page has the figures its notebook stored, as ``<img>`` tags
  whose files exist;
- every name of ``ctrlbounds.__all__`` and ``ctrlbounds.lmi.__all__`` has its
  API page, which documents it.
"""

from __future__ import annotations

import html.parser
import json
import pathlib
import posixpath
import urllib.parse

import pytest

import ctrlbounds as cb
import ctrlbounds.lmi as lmi

ROOT = pathlib.Path(__file__).resolve().parents[1]
SITE = ROOT / "docs" / "_build" / "html"
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
BUILD = 'sphinx-build -W --keep-going -b html docs docs/_build/html'

MAX_HEADER_LINKS = 6
MAX_LINK_CHARS = 30
MAX_HEADER_CHARS = 70                   # one row at 1280 px (module docstring)
RAW_TEX = ("\\(", "$")


class Page(html.parser.HTMLParser):
    """What the checks need of one HTML page.

    Attributes: ``title`` (text of ``<title>``), ``header`` (texts of the
    header's top-level items: links and the theme's "More" button),
    ``nav_links`` (texts of the other links in navigation: every ``<nav>``
    but the page's table of contents, and the previous/next links), ``images``
    (``src`` of every ``<img>``), ``scripts`` (``src`` of every
    ``<script>``) and ``ids`` (every ``id``).
    """

    def __init__(self, text=""):
        super().__init__(convert_charrefs=True)
        self.title, self.header, self.nav_links = "", [], []
        self.images, self.scripts, self.ids = [], [], set()
        self._stack = []                # (tag, role) of open elements
        self._text = None               # the text being collected, and where it goes
        self._headers = 0
        self.feed(text)
        self.close()

    VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta",
            "source", "track", "wbr"}

    def _role(self, tag, attrs):
        classes = (attrs.get("class") or "").split()
        if tag == "title":
            return "title"
        if tag == "ul" and "bd-navbar-elements" in classes:
            self._headers += 1          # the theme repeats the header in the narrow-screen sidebar
            return "header" if self._headers == 1 else None
        if tag == "nav":
            return "toc" if "page-toc" in classes else "nav"
        if tag == "a" and {"left-prev", "right-next"} & set(classes):
            return "prevnext"
        return None

    def _inside(self, role):
        return any(r == role for _, r in self._stack)

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if attrs.get("id"):
            self.ids.add(attrs["id"])
        if tag == "img":
            self.images.append(attrs.get("src", ""))
        elif tag == "script" and attrs.get("src"):
            self.scripts.append(attrs["src"])
        role = self._role(tag, attrs)
        parent_is_header = bool(self._stack) and self._stack[-1][1] == "header"
        if tag == "li" and parent_is_header:
            self._text = ("header", [])
        elif role == "title" and not self.title:           # the page's, not an icon's
            self._text = ("title", [])
        elif (tag == "a" and self._text is None and self._inside("nav") and not self._inside("toc")
              or role == "prevnext"):
            self._text = ("nav", [], len(self._stack))
        if tag not in self.VOID:
            self._stack.append((tag, role))

    def handle_endtag(self, tag):
        if tag in self.VOID:
            return
        while self._stack:              # tolerate unclosed elements
            open_tag, _ = self._stack.pop()
            if open_tag == tag:
                break
        if self._text is None:
            return
        kind, parts = self._text[0], self._text[1]
        text = " ".join("".join(parts).split())
        if kind == "header" and tag == "li" and self._stack and self._stack[-1][1] == "header":
            self.header.append(text)
            self._text = None
        elif kind == "title" and tag == "title":
            self.title = text
            self._text = None
        elif kind == "nav" and tag == "a" and len(self._stack) < self._text[2] + 1:
            self.nav_links.append(text)
            self._text = None

    def handle_data(self, data):
        if self._text is not None:
            self._text[1].append(data)


def raw_tex(text):
    """The raw TeX markers of ``RAW_TEX`` found in `text` (a list)."""
    return [marker for marker in RAW_TEX if marker in text]


# -- the checker itself, on small pages (these run without a build) -------------------------

SAMPLE = """<html><head><title>Quickstart: keep \\(y\\) inside &#8212; site</title>
<script src="_static/mathjax/tex-chtml.js"></script></head><body>
<nav><ul class="bd-navbar-elements navbar-nav">
<li class="nav-item"><a class="nav-link" href="t.html">Tutorials</a></li>
<li class="nav-item dropdown"><button>More</button>
<ul><li><a href="x.html">X <span>$y$</span></a></li></ul></li>
</ul></nav>
<div class="sidebar"><nav><ul class="bd-navbar-elements"><li><a href="t.html">Tutorials</a></li></ul></nav></div>
<nav class="bd-docs-nav"><ul><li><a href="a.html">A <span class="math">\\(a\\)</span></a></li></ul></nav>
<nav class="page-toc"><a href="#s">Section \\(s\\)</a></nav>
<main><section id="quickstart"><img src="_images/f.png"><br><p>text</section></main>
<a class="right-next" href="n.html"><p class="prev-next-title">Next page</p></a>
</body></html>"""


def test_the_checker_reads_header_titles_links_images():
    page = Page(SAMPLE)
    assert page.title == "Quickstart: keep \\(y\\) inside \u2014 site"
    assert page.header == ["Tutorials", "More X $y$"]
    assert page.nav_links == ["Tutorials", "A \\(a\\)", "Next page"]   # no toc; header's copy
    assert page.images == ["_images/f.png"] and page.scripts == ["_static/mathjax/tex-chtml.js"]
    assert "quickstart" in page.ids
    assert raw_tex(page.title) == ["\\("] and raw_tex("a $ b") == ["$"] and raw_tex("y") == []


# -- the built site -------------------------------------------------------------------------

def newer_source(built):
    """A source of the site changed after the build that wrote `built` (None if none)."""
    sources = [ROOT / "CHANGELOG.md", *(ROOT / "notebooks").glob("*.ipynb"),
               *(ROOT / "ctrlbounds").rglob("*.py"),
               *(p for p in (ROOT / "docs").rglob("*") if p.is_file()
                 and not {"_build", "generated", "tutorials"} & set(p.relative_to(ROOT / "docs").parts))]
    since = built.stat().st_mtime
    return next((p for p in sources if p.stat().st_mtime > since), None)


@pytest.fixture(scope="module")
def site():
    """``{path relative to the site: Page}`` of every HTML page of the built site.

    Skips when there is no site, or when a source changed after it was built
    (README's test command runs before the docs command builds it).
    """
    built = SITE / ".buildinfo"                 # written by every build
    if not built.exists():
        pytest.skip(f"the documentation site is not built ({SITE.relative_to(ROOT)} has no "
                    f".buildinfo); README's docs command builds it ({BUILD}) and then runs this file")
    newer = newer_source(built)
    if newer is not None:
        pytest.skip(f"the built site is older than {newer.relative_to(ROOT)}; README's docs "
                    f"command builds it again ({BUILD}) and then runs this file")
    return {path.relative_to(SITE).as_posix(): Page(path.read_text(encoding="utf-8"))
            for path in sorted(SITE.rglob("*.html")) if "_static" not in path.parts}


def _target(page_path, src):
    """The file of the site that `src`, written on the page at `page_path`, points to."""
    path = urllib.parse.unquote(urllib.parse.urlsplit(src).path)
    return SITE / posixpath.normpath(posixpath.join(posixpath.dirname(page_path), path))


def test_the_header_has_a_few_short_links_on_one_row(site):
    index = site["index.html"]
    assert 1 <= len(index.header) <= MAX_HEADER_LINKS, index.header
    assert all(len(text) <= MAX_LINK_CHARS for text in index.header), index.header
    assert sum(map(len, index.header)) <= MAX_HEADER_CHARS, index.header
    different = {path: page.header for path, page in site.items()
                 if page.header and page.header != index.header}
    assert not different, f"pages whose header differs from the index's: {different}"


def test_no_raw_tex_in_titles_or_navigation(site):
    found = {}
    for path, page in site.items():
        for text in [page.title, *page.nav_links, *page.header]:
            if raw_tex(text):
                found.setdefault(path, []).append(text)
    assert not found, f"raw TeX in titles or navigation links: {found}"


def test_mathjax_is_served_by_the_site(site):
    mathjax = {path: [s for s in page.scripts if "mathjax" in s.lower()] for path, page in site.items()}
    mathjax = {path: scripts for path, scripts in mathjax.items() if scripts}
    assert "tutorials/00_quickstart.html" in mathjax, "the quickstart loads no MathJax"
    remote = {path: s for path, s in mathjax.items() if any("://" in x or x.startswith("//") for x in s)}
    assert not remote, f"MathJax from the network: {remote}"
    missing = {path: s for path, s in mathjax.items() if not all(_target(path, x).exists() for x in s)}
    assert not missing, f"MathJax scripts missing from the site: {missing}"


def _stored_figures(notebook):
    nb = json.loads(notebook.read_text(encoding="utf-8"))
    return sum(1 for cell in nb["cells"] if cell["cell_type"] == "code"
               for out in cell.get("outputs", [])
               if any(kind.startswith("image/") for kind in out.get("data", {})))


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_every_tutorial_shows_its_figures(site, notebook):
    path = f"tutorials/{notebook.stem}.html"
    assert path in site, f"no page {path} for {notebook.name}"
    images = site[path].images
    missing = [src for src in images if not src.startswith("data:") and not _target(path, src).is_file()]
    assert not missing, f"{path}: img tags whose files do not exist: {missing}"
    expected = _stored_figures(notebook)
    assert len(images) >= expected, f"{path} has {len(images)} images, its notebook stores {expected}"


def _api_pages():
    for module in (cb, lmi):
        for name in module.__all__:
            full = f"{module.__name__}.{name}"
            if type(getattr(module, name)).__name__ == "module":   # cb.lmi: its own page
                yield full, f"api/{name}.html", f"module-{full}"
            else:
                yield full, f"api/generated/{full}.html", full


def test_every_public_name_has_its_api_page(site):
    pages = list(_api_pages())
    assert len(pages) == len(cb.__all__) + len(lmi.__all__)
    missing = [path for _, path, _ in pages if path not in site]
    assert not missing, f"API pages missing: {missing}"
    undocumented = [path for _, path, anchor in pages if anchor not in site[path].ids]
    assert not undocumented, f"API pages that do not document their name: {undocumented}"
