"""A run in a notebook: ``vddo.load_run(folder)`` and ``vddo.Trajectory.load(npz)`` show the
recorded page in an iframe and the figures, through IPython's own display formatter; the HTML
is read back with the standard library's parser (which undoes the escaping) and compared with
the files the run wrote, byte for byte."""

import base64
import json
import shutil
import time
from html.parser import HTMLParser
from pathlib import Path

import pytest

import vddo
from vddo.cli.commands import main

formatters = pytest.importorskip("IPython.core.formatters")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("nb") / "run"
    assert (
        main(["run", "planar3_joint_spiric", "--t-final", "1", "--out", str(out), "--quiet"]) == 0
    )
    return out


class _Tags(HTMLParser):
    """Every tag's attributes (unescaped by the parser), by tag name."""

    def __init__(self):
        super().__init__()
        self.tags = {}

    def handle_starttag(self, tag, attrs):
        self.tags.setdefault(tag, []).append(dict(attrs))


def _shown(obj):
    data, _ = formatters.DisplayFormatter().format(obj)
    p = _Tags()
    p.feed(data["text/html"])
    return data, p.tags


def _png(src: str) -> bytes:
    head, _, b64 = src.partition(",")
    assert head == "data:image/png;base64"
    return base64.b64decode(b64)


def _check_run(data, tags, folder: Path):
    pngs = sorted(folder.glob("*.png"))
    assert len(pngs) >= 2  # the run wrote its figures
    (frame,) = tags["iframe"]
    assert frame["srcdoc"] == (folder / "recording.html").read_text(encoding="utf-8")
    shown = sorted(_png(t["src"]) for t in tags["img"])
    assert shown == sorted(p.read_bytes() for p in pngs)
    assert base64.b64decode(data["image/png"]) in shown
    verdict = json.loads((folder / "summary.json").read_text())["verdict"]
    assert f"<b>verdict</b>: {verdict}" in data["text/html"]


def test_load_run_shows_page_and_figures(run_dir):
    run = vddo.load_run(run_dir)
    assert run.folder == run_dir.resolve() and run.page == run_dir / "recording.html"
    assert run.summary["verdict"] == run.verdict
    assert len(run.trajectory.t) == 1001  # 1 s at dt = 2 ms
    data, tags = _shown(run)
    _check_run(data, tags, run_dir)
    assert str(run_dir.resolve()) in data["text/plain"]


def test_loaded_trajectory_shows_its_run_folder(run_dir):
    tr = vddo.Trajectory.load(run_dir / "trajectory.npz")
    data, tags = _shown(tr)
    _check_run(data, tags, run_dir)
    assert data["text/plain"].startswith("Trajectory: 1.000 s, 1000 ticks, nq = 3, nv = 3")


def test_page_linked_by_a_relative_path(run_dir, tmp_path, monkeypatch):
    """Not embedded (asked, or past EMBED_MAX): the iframe's src, relative to the working
    folder (the kernel's, in Jupyter the notebook's), leads to the page."""
    from vddo.sim import display

    work = tmp_path / "notebooks"
    work.mkdir()
    monkeypatch.chdir(work)
    (frame,) = _shown(vddo.load_run(run_dir, embed=False))[1]["iframe"]
    assert "srcdoc" not in frame and not Path(frame["src"]).is_absolute()
    assert (work / frame["src"]).resolve() == (run_dir / "recording.html").resolve()
    monkeypatch.setattr(display, "EMBED_MAX", (run_dir / "recording.html").stat().st_size - 1)
    (frame,) = _shown(vddo.load_run(run_dir))[1]["iframe"]
    assert "srcdoc" not in frame and (work / frame["src"]).resolve().is_file()


def test_a_trajectory_without_its_run_shows_no_page(run_dir, tmp_path):
    """A fresh run, or an .npz saved among files vddo did not write beside it, shows its
    text only: no iframe, no image taken from the folder."""
    sc = vddo.load_scenario("planar3_joint_spiric")
    tr = sc.run(t_final=0.05)
    data, tags = _shown(tr)
    assert "iframe" not in tags and "img" not in tags and "image/png" not in data
    shutil.copy(run_dir / "time_series.png", tmp_path / "time_series.png")
    shutil.copy(run_dir / "recording.html", tmp_path / "recording.html")
    tr.save(tmp_path / "mine.npz")
    data, tags = _shown(vddo.Trajectory.load(tmp_path / "mine.npz"))
    assert "iframe" not in tags and "img" not in tags
    # the same files beside a trajectory.npz in a folder without a manifest: a copied run
    tr.save(tmp_path / "trajectory.npz")
    data, tags = _shown(vddo.Trajectory.load(tmp_path / "trajectory.npz"))
    assert len(tags["iframe"]) == 1 and len(tags["img"]) == 1


def test_load_run_of_a_folder_without_a_run(tmp_path):
    with pytest.raises(vddo.ConfigError, match=r"holds no trajectory\.npz"):
        vddo.load_run(tmp_path)


def _chromium():
    return next((p for c in ("chromium", "chromium-browser") if (p := shutil.which(c))), None)


@pytest.mark.skipif(_chromium() is None, reason="Chromium not installed (.ci/run installs it)")
def test_the_notebook_html_plays_in_a_browser(run_dir, tmp_path):
    """The output's HTML as a notebook front end puts it in its page: in Chromium the iframe's
    meshcat viewer loads the run's animation and every figure decodes."""
    from vddo.viz.cdp import Browser

    data, tags = _shown(vddo.load_run(run_dir))
    page = tmp_path / "output.html"
    page.write_text(f"<html><body>{data['text/html']}</body></html>", encoding="utf-8")
    probe = (
        "(() => { const w = document.querySelector('iframe').contentWindow;"
        " return [w.viewer ? w.viewer.animator.actions.length : 0,"
        " [...document.images].map(i => i.naturalWidth)]; })()"
    )
    with Browser(_chromium(), 900, 700) as b:
        b.open(page)
        deadline = time.monotonic() + 30
        while (r := b.evaluate(probe))[0] == 0 and time.monotonic() < deadline:
            time.sleep(0.1)
    assert r[0] > 0  # the animation's tracks are loaded in the iframe
    assert len(r[1]) == len(tags["img"]) and min(r[1]) > 100, r
