"""``vddo video``: a run's recorded page rendered frame by frame in headless Chromium and encoded
by ffmpeg (imageio-ffmpeg); the clip is read back with ffmpeg and checked: its frame count is
fps × the run's length, its frames are of --size, not blank, and they change as the robot moves.
Without a browser: one line saying how to install one, exit 2, nothing written."""

import shutil
import time

import numpy as np
import pytest

from vddo.cli.commands import main
from vddo.viz.cdp import BROWSERS

imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")

CHROMIUM = next((p for c in BROWSERS if (p := shutil.which(c))), None)
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None,
    reason="Chromium not installed (Debian package 'chromium'; .ci/run installs it)",
)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A 2 s run of the planar arm with its recorded page (no figures: not needed here)."""
    out = tmp_path_factory.mktemp("video") / "run"
    args = ["run", "planar3_joint_spiric", "--t-final", "2", "--out", str(out)]
    assert main([*args, "--quiet", "--no-figures"]) == 0
    return out


def _frames(path):
    """(W, H), the frames (F×H×W×3 uint8) of a video file, decoded by ffmpeg."""
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    return (w, h), np.array([np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in gen])


def _check_clip(path, size, n_expected, moving_min):
    got, frames = _frames(path)
    assert got == size
    assert abs(len(frames) - n_expected) <= 1, (len(frames), n_expected)
    # not blank: every frame holds a scene (sky gradient, grid, robot), not one flat colour
    std = frames.reshape(len(frames), -1).astype(float).std(axis=1)
    assert std.min() > 10.0, std.min()
    # not all equal, and changing through the clip: the robot moves, the trail grows
    step = np.abs(np.diff(frames.astype(np.int16), axis=0)).mean(axis=(1, 2, 3))
    assert (step > 0.05).mean() >= moving_min, step
    assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 0.3
    return frames


@needs_chromium
def test_mp4_of_a_2s_run(run_dir, capsys):
    t0 = time.perf_counter()
    rc = main(["video", str(run_dir / "trajectory.npz"), "--fps", "15", "--size", "320x240"])
    wall = time.perf_counter() - t0
    assert rc == 0
    out = run_dir / "recording.mp4"
    _check_clip(out, (320, 240), 30, 0.8)
    line = capsys.readouterr().out
    assert "30 frames 320x240 at 15 fps" in line
    print(f"\n{line.strip()} [{wall / 30 * 1e3:.0f} ms per frame, whole command]")
    # the video is one of the run folder's files now: a second one replaces it, and
    # `vddo run --out` on the folder replaces the whole run again (video included)
    from vddo.outputs import foreign_files, read_manifest

    assert "recording.mp4" in read_manifest(run_dir)["files"] and not foreign_files(run_dir)
    assert main(["video", str(run_dir), "--fps", "5", "--size", "160x120", "--quiet"]) == 0
    assert _frames(out)[0] == (160, 120) and not foreign_files(run_dir)


@needs_chromium
def test_gif_of_a_2s_run(run_dir, tmp_path, capsys):
    out = tmp_path / "clip.gif"
    rc = main(["video", str(run_dir), "--out", str(out), "--fps", "10", "--size", "200x150"])
    assert rc == 0
    assert out.read_bytes()[:6] == b"GIF89a"
    _check_clip(out, (200, 150), 20, 0.8)
    assert "20 frames 200x150 at 10 fps" in capsys.readouterr().out
    assert [p.name for p in tmp_path.iterdir()] == ["clip.gif"]  # no temporary file left


def test_without_a_browser_one_line_and_nothing_written(run_dir, tmp_path, monkeypatch, capsys):
    empty = tmp_path / "bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))  # no Chromium to be found
    out = tmp_path / "clip.mp4"
    assert main(["video", str(run_dir), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "apt-get install chromium" in err[0] and "--browser" in err[0]
    assert list(tmp_path.iterdir()) == [empty]


@pytest.mark.parametrize(
    "args, says",
    [
        (["--out", "{tmp}/clip.avi"], "a video is written as .mp4 or .gif"),
        (["--out", "{tmp}/clip.mp4", "--size", "321x240"], "even width and height"),
        (["--out", "{tmp}/clip.mp4", "--size", "12x4000"], "WIDTHxHEIGHT"),
        (["--out", "{tmp}/clip.mp4", "--size", "big"], "WIDTHxHEIGHT"),
        (["--out", "{tmp}/clip.mp4", "--fps", "0"], "--fps must be a positive number"),
        (["--out", "{tmp}/no/such/clip.mp4"], "does not exist"),
        (["--out", "{tmp}/mine.mp4"], "was not written by vddo"),
        (["--out", "{tmp}/clip.mp4", "--browser", "{tmp}/nothing"], "not an executable"),
    ],
)
def test_bad_options_exit_2_before_any_work(run_dir, tmp_path, capsys, args, says):
    mine = tmp_path / "mine.mp4"
    mine.write_bytes(b"the user's own video")
    args = [a.format(tmp=tmp_path) for a in args]
    assert main(["video", str(run_dir), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.mp4"]
    assert mine.read_bytes() == b"the user's own video"


def test_a_run_without_its_page_says_how_to_write_it(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", "planar3_joint_spiric", "--t-final", "0.2", "--out", str(out), "--quiet"]
    assert main([*args, "--no-figures", "--no-record"]) == 0
    capsys.readouterr()
    assert main(["video", str(out / "trajectory.npz")]) == 2
    assert "vddo view" in capsys.readouterr().err
    assert not (out / "recording.mp4").exists()
