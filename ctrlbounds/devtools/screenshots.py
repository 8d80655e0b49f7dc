"""Screenshots of the built documentation site, as a reader's browser shows it.

A look at the site in a real browser (headless Chromium, 1280 x 900 px)::

    sphinx-build -W --keep-going -b html docs docs/_build/html
    python -m ctrlbounds.devtools.screenshots DIR              # DIR/index.png, ...
    python -m ctrlbounds.devtools.screenshots DIR --site PATH  # another built site

Four PNG files: the index page, one API page (``cb.simulate``) and one
tutorial (the quickstart) in a 1280 x 900 window, and the same tutorial in a
1280 x 2700 window (``tutorial-long.png``, down to its first figures).  What they show is what ``tests/docs_site_test.py`` cannot: whether
the header fits on one row, whether the formulas are typeset, whether the
figures appear.  The pages are opened from disk (``file://``), as a reader
without network opens them.

Chromium is Debian's ``chromium`` package (``apt-get install chromium``); the
environment variable ``CTRLBOUNDS_CHROMIUM`` names another binary.  Without
one the command exits with status 2 and says how to install it.  Not part of
CI.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile

__all__ = ["PAGES", "find_browser", "screenshot", "main"]

ROOT = pathlib.Path(__file__).resolve().parents[2]
SITE = ROOT / "docs" / "_build" / "html"

#: Screenshot name -> page of the built site.
PAGES = {
    "index": "index.html",
    "api": "api/generated/ctrlbounds.simulate.html",
    "tutorial": "tutorials/00_quickstart.html",
}
WINDOW = (1280, 900)                 # a laptop's browser window
LONG_WINDOW = (1280, 2700)           # the tutorial down to its first figures
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
INSTALL = ("no Chromium found (looked for {}, and $CTRLBOUNDS_CHROMIUM); install Debian's "
           "chromium package: sudo apt-get update && sudo apt-get install -y chromium")
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars")


def find_browser():
    """Path of a Chromium binary, or None.

    ``$CTRLBOUNDS_CHROMIUM`` first, then the names of ``BROWSERS`` on the
    ``PATH``.

    Examples
    --------
    >>> found = find_browser()
    >>> found is None or pathlib.Path(found).exists()
    True
    """
    named = os.environ.get("CTRLBOUNDS_CHROMIUM")
    if named:
        return shutil.which(named)
    return next(filter(None, map(shutil.which, BROWSERS)), None)


def screenshot(browser, url, png, *, size=WINDOW, timeout=120):
    """Save a PNG of `url` as headless Chromium shows it in a `size` window.

    Parameters
    ----------
    browser : str
        The Chromium binary (:func:`find_browser`).
    url : str
        The page, e.g. ``file:///.../index.html#section``.
    png : str or pathlib.Path
        The file written.
    size : tuple of int, optional
        Window width and height in pixels.
    timeout : float, optional
        Seconds allowed to Chromium.

    Returns
    -------
    pathlib.Path
        `png`.

    Raises
    ------
    RuntimeError
        When Chromium wrote no file (its error output is in the message).
    """
    png = pathlib.Path(png).resolve()
    png.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory(prefix="ctrlbounds-chromium-") as profile:
        command = [browser, *FLAGS, f"--user-data-dir={profile}", f"--screenshot={png}",
                   f"--window-size={size[0]},{size[1]}",
                   "--virtual-time-budget=10000",      # let MathJax typeset before the shot
                   url]
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout, check=False)
    if not png.exists():
        raise RuntimeError(f"Chromium wrote no {png.name} for {url} (exit {done.returncode}): "
                           f"{done.stderr.strip()[-2000:]}")
    return png


def main(argv=None):
    """Command line: ``DIR [--site PATH]``; 0 on success, 2 without Chromium or site."""
    parser = argparse.ArgumentParser(prog="python -m ctrlbounds.devtools.screenshots",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=pathlib.Path, help="folder for the PNG files")
    parser.add_argument("--site", type=pathlib.Path, default=SITE,
                        help=f"the built site (default: {SITE.relative_to(ROOT)})")
    args = parser.parse_args(argv)
    browser = find_browser()
    if browser is None:
        print(INSTALL.format(", ".join(BROWSERS)), file=sys.stderr)
        return 2
    site = args.site.resolve()
    missing = [page for page in PAGES.values() if not (site / page).exists()]
    if missing:
        print(f"{site} has no {', '.join(missing)}; build the site first: "
              "sphinx-build -W --keep-going -b html docs docs/_build/html", file=sys.stderr)
        return 2
    shots = {name: ((site / page).as_uri(), WINDOW) for name, page in PAGES.items()}
    shots["tutorial-long"] = ((site / PAGES["tutorial"]).as_uri(), LONG_WINDOW)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, (url, size) in shots.items():
        print(screenshot(browser, url, args.out / f"{name}.png", size=size), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
