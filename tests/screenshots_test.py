"""``python -m ctrlbounds.devtools.screenshots``, without a real browser.

The screenshots themselves are not part of CI (they need Chromium); these
tests run the command with no browser and with a stand-in that writes the
PNG files, to check its messages, its pages and the flags it passes.
"""

import os
import stat
import sys

import pytest

from ctrlbounds.devtools import screenshots


@pytest.fixture
def no_browser(monkeypatch):
    monkeypatch.delenv("CTRLBOUNDS_CHROMIUM", raising=False)
    monkeypatch.setattr(screenshots.shutil, "which", lambda name: None)


@pytest.fixture
def site(tmp_path):
    """A built site with the pages the command shoots."""
    root = tmp_path / "html"
    for page in screenshots.PAGES.values():
        (root / page).parent.mkdir(parents=True, exist_ok=True)
        (root / page).write_text("<html><title>page</title></html>")
    return root


@pytest.fixture
def fake_browser(tmp_path, monkeypatch):
    """A stand-in for Chromium that writes its ``--screenshot`` file and logs its arguments."""
    log = tmp_path / "calls.log"
    script = tmp_path / "chromium"
    script.write_text(
        f"#!{sys.executable}\n"
        "import sys\n"
        f"open({str(log)!r}, 'a').write(' '.join(sys.argv[1:]) + '\\n')\n"
        "png = next(a for a in sys.argv if a.startswith('--screenshot='))[len('--screenshot='):]\n"
        "open(png, 'wb').write(b'\\x89PNG')\n")
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv("CTRLBOUNDS_CHROMIUM", str(script))
    return log


def test_without_chromium_it_says_how_to_install_it(no_browser, tmp_path, capsys):
    assert screenshots.find_browser() is None
    assert screenshots.main([str(tmp_path / "shots")]) == 2
    err = capsys.readouterr().err
    assert "no Chromium found" in err and "apt-get install -y chromium" in err
    assert not (tmp_path / "shots").exists()


def test_without_a_built_site_it_says_how_to_build_it(fake_browser, tmp_path, capsys):
    assert screenshots.main([str(tmp_path / "shots"), "--site", str(tmp_path / "nothing")]) == 2
    assert "build the site first: sphinx-build -W" in capsys.readouterr().err


def test_it_shoots_each_page_headless_at_1280_px(fake_browser, site, tmp_path, capsys):
    out = tmp_path / "shots"
    assert screenshots.main([str(out), "--site", str(site)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["api.png", "index.png", "tutorial-long.png",
                                                      "tutorial.png"]
    calls = fake_browser.read_text().splitlines()
    assert len(calls) == 4
    for call in calls:
        for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                     "--disable-background-networking", "--disable-component-update",
                     "--disable-sync", "--user-data-dir=", "--window-size=1280,"):
            assert flag in call
        assert call.split()[-1].startswith("file://")
    assert "api/generated/ctrlbounds.simulate.html" in calls[1]
    assert "--window-size=1280,2700" in calls[3]
    assert str(out / "index.png") in capsys.readouterr().out


@pytest.mark.skipif(not os.path.exists("/bin/true"), reason="needs /bin/true")
def test_a_browser_that_writes_nothing_is_an_error(tmp_path):
    with pytest.raises(RuntimeError, match="^Chromium wrote no shot.png for file:///x.html"):
        screenshots.screenshot("/bin/true", "file:///x.html", tmp_path / "shot.png")
