"""meshcat: the recording rendered in a real browser, the live stream to a real server, the
server on loopback only."""

import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from vddo import scenario
from vddo.cli.commands import main


# ------------------------------------------------------------------ viewer
def _listening(port: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp*) with a LISTEN socket on ``port``."""
    found = []
    for f in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(f).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.rsplit(":", 1)
            if state == "0A" and int(p, 16) == port:
                found.append(addr)
    return found


def test_meshcat_server_listens_on_loopback_only():
    from urllib.parse import urlparse

    from vddo.viz.meshcat_viz import start_server

    proc, zmq_url, web_url = start_server()
    try:
        for url in (zmq_url, web_url):
            port = urlparse(url).port
            addrs = _listening(port)
            assert addrs, (url, addrs)
            assert all(a in ("0100007F", "00000000000000000000000001000000") for a in addrs), addrs
    finally:
        proc.kill()
        proc.wait()


def test_live_streams_while_the_run_goes_on(tmp_path, monkeypatch, capsys):
    """--live: frames go out during the simulation, paced at --speed (here 4× real time at
    20 fps: 2 s of run is ≥ 0.5 s of wall time and 11 frames)."""
    from vddo.viz import meshcat_viz

    seen = []
    real = meshcat_viz.LiveViewer.observe

    def spy(self, t, q):
        seen.append((t, time.perf_counter()))
        return real(self, t, q)

    monkeypatch.setattr(meshcat_viz.LiveViewer, "observe", spy)
    monkeypatch.chdir(tmp_path)
    rc = main(
        [
            "run",
            "planar3_joint_spiric",
            "--t-final",
            "2",
            "--live",
            "--fps",
            "20",
            "--speed",
            "4",
            "--quiet",
            "--no-record",
            "--no-figures",
        ]
    )
    assert rc == 0
    assert "streamed 11 frames" in capsys.readouterr().out
    ts = np.array(seen)
    assert len(ts) == 11 and ts[-1, 0] == pytest.approx(2.0)
    # paced: wall time between first and last frame ≈ 2 s / 4
    assert 0.45 < ts[-1, 1] - ts[0, 1] < 1.5


def _chromium():
    for c in ("chromium", "chromium-browser", "google-chrome"):
        p = shutil.which(c)
        if p:
            return p
    return None


@pytest.mark.skipif(
    _chromium() is None,
    reason="Chromium not installed (Debian package "
    "'chromium'; .ci/run installs it) — the recorded-page screenshot needs it",
)
def test_recording_renders_a_robot_in_chromium(tmp_path):
    from PIL import Image

    from vddo.viz.meshcat_viz import record_html

    sc = scenario.load("planar3_joint_spiric")
    tr = sc.run(t_final=0.5)
    page = record_html(sc.robot, tr, tmp_path / "rec.html", cmap=sc.cmap)
    # the same page with the robot hidden is the empty-scene baseline
    empty = tmp_path / "empty.html"
    empty.write_text(
        page.read_text().replace(
            "</body>",
            "<script>setTimeout(()=>{"
            "viewer.scene_tree.find(['meshcat','planar_3dof']).object.visible=false;"
            "},500)</script></body>",
        )
    )
    shots = []
    for src in (page, empty):
        png = tmp_path / f"{src.stem}.png"
        subprocess.run(
            [
                _chromium(),
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--use-gl=swiftshader",
                "--enable-unsafe-swiftshader",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
                f"--user-data-dir={tmp_path}/ud",
                "--virtual-time-budget=4000",
                "--window-size=800,600",
                f"--screenshot={png}",
                src.as_uri(),
            ],
            check=True,
            capture_output=True,
            timeout=120,
        )
        shots.append(np.asarray(Image.open(png).convert("RGB"), float))
    robot, bg = shots

    def orange(im):  # the arm's material; sky, grid and base are blue or grey
        return ((im[..., 0] > 150) & (im[..., 1] < 150) & (im[..., 2] < 100)).mean()

    assert orange(robot) > 5e-4, orange(robot)  # ≈ 0.2 % of the page here
    # the same page with the robot hidden: only the red x-axis of the world triad is left
    assert orange(robot) > 10 * orange(bg), (orange(robot), orange(bg))
    assert np.abs(robot - bg).mean() > 0.1


def test_live_streams_to_a_real_meshcat_server():
    """--live: a meshcat server on 127.0.0.1 serves the viewer page while frames stream in, at
    the requested rate (here 4× real time at 20 fps)."""
    import urllib.request

    from vddo.viz.meshcat_viz import play_live

    sc = scenario.load("planar3_joint_spiric")
    tr = sc.run(t_final=2.0)
    seen = {}

    def probe(url):
        with urllib.request.urlopen(url, timeout=10) as r:
            seen["status"], seen["body"] = r.status, r.read(2000).decode(errors="replace")

    info = play_live(sc.robot, tr, fps=20.0, speed=4.0, cmap=sc.cmap, on_done=probe)
    assert info["url"].startswith("http://127.0.0.1:")
    assert seen["status"] == 200 and "meshcat" in seen["body"].lower()
    assert info["frames"] == 11  # 2 s at 4× is 0.5 s of playback at 20 fps
    assert 0.4 < info["seconds"] < 2.0
