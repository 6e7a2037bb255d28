"""``vddo video``: the recorded page of a run, as an MP4 or a GIF (:mod:`vddo.viz.video`).

The video goes beside the run (``recording.mp4`` in its folder) unless ``--out`` says where. An
existing file is replaced only where vddo wrote it: listed, unchanged, in the manifest of the
folder it is in (a run folder, a ``--figures`` folder); the new video is then added to that
manifest, so the folder stays one vddo may replace (``vddo run --out`` on it again).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from vddo.exceptions import ConfigError, OutputError

PAGE = "recording.html"
DEFAULT_NAME = "recording.mp4"


def _run_files(run: str) -> tuple[Path, Path]:
    """(trajectory.npz, recording.html beside it) of ``RUN`` (the .npz or its folder)."""
    p = Path(run)
    npz = p / "trajectory.npz" if p.is_dir() else p
    if not npz.is_file():
        raise ConfigError(
            f"{run!r}: no such trajectory (give the trajectory.npz vddo run wrote, or its folder)",
            value=run,
        )
    return npz, npz.with_name(PAGE)


def check_video_out(path: str | Path, flag: str = "--out") -> Path:
    """The absolute ``path`` if vddo may write a video there: its folder exists and is
    writable, and the file is absent or one vddo wrote (its folder's manifest lists it,
    unchanged). Raise :class:`OutputError` otherwise; nothing is touched."""
    from vddo.outputs import foreign_files, read_manifest

    p = Path(os.path.abspath(path))
    where = f"{flag} {str(path)!r}: folder {str(p.parent)!r}"
    if not p.parent.is_dir():
        raise OutputError(f"{where} does not exist", str(path))
    if not os.access(p.parent, os.W_OK | os.X_OK):
        raise OutputError(f"{where} is not writable", str(path))
    if p.exists() or p.is_symlink():
        man = read_manifest(p.parent)
        listed = man is not None and p.name in man["files"] and p.is_file()
        changed = {p.name, f"{p.name} (changed)"} & set(foreign_files(p.parent))
        if not listed or changed:
            raise OutputError(
                f"{flag} {str(path)!r} exists and was not written by vddo (or changed since); it "
                f"is left untouched: give another {flag}",
                path=str(path),
            )
    return p


def cmd_video(a: argparse.Namespace) -> int:
    from vddo.cli.common import positive_option
    from vddo.outputs import read_manifest, record
    from vddo.sim.trajectory import Trajectory
    from vddo.viz.cdp import find_browser
    from vddo.viz.video import DEFAULT_SIZE, check_format, parse_size, write_video

    # every option and the output path, then the browser, before any frame is rendered
    positive_option(a, "fps", "--fps")
    npz, page = _run_files(a.run)
    shown = Path(a.out) if a.out else npz.with_name(DEFAULT_NAME)  # as the user would type it
    out = check_video_out(shown)
    size = parse_size(a.size) if a.size else DEFAULT_SIZE.get(out.suffix.lower(), (1280, 720))
    check_format(out, size)
    tr = Trajectory.load(npz)
    if not page.is_file():
        raise ConfigError(
            f"{str(page)!r} does not exist: write the run's page with `vddo view {npz}`",
            value=str(page),
        )
    browser = find_browser(a.browser)
    duration = float(tr.t[-1] - tr.t[0])
    bar = None
    if not a.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        from vddo.viz.video import frame_times

        bar = tqdm(total=len(frame_times(duration, a.fps)), unit="frame", leave=False)
    try:
        info = write_video(page, out, duration, a.fps, size, browser, bar.update if bar else None)
    finally:
        if bar is not None:
            bar.close()
    if read_manifest(out.parent) is not None:  # a vddo folder: the video is one of its files
        record(out.parent, out)
    w, h = info.size
    print(
        f"{shown}: {info.frames} frames {w}x{h} at {info.fps:g} fps ({duration:.2f} s), "
        f"{info.bytes / 1e6:.2f} MB, in {info.seconds:.1f} s "
        f"({1e3 * info.seconds_per_frame:.0f} ms per frame)"
    )
    return 0


def add_video_parser(sub: argparse._SubParsersAction) -> None:
    """The ``video`` subcommand's options."""
    from vddo.viz.cdp import BROWSERS
    from vddo.viz.video import DEFAULT_FPS

    v = sub.add_parser(
        "video", help="an MP4 or GIF of a run's recorded page, rendered in headless Chromium"
    )
    v.add_argument("run", help="a trajectory.npz written by vddo run (or its folder)")
    v.add_argument(
        "--out",
        help=f"the video, .mp4 or .gif (default: {DEFAULT_NAME} beside the run); an existing "
        "file is replaced only where vddo wrote it",
    )
    v.add_argument(
        "--fps",
        type=float,
        default=DEFAULT_FPS,
        help="frames per second of simulated time (the video lasts as long as the run)",
    )
    v.add_argument(
        "--size", metavar="WxH", help="frame size in pixels (default 1280x720; a GIF 640x360)"
    )
    v.add_argument(
        "--browser",
        metavar="PATH",
        help=f"the Chromium executable (default: the first of {', '.join(BROWSERS)} on PATH)",
    )
    v.add_argument("--quiet", action="store_true", help="no progress bar")
    v.set_defaults(fn=cmd_video)
