"""A recorded page made into a video: each frame rendered by headless Chromium, encoded by ffmpeg.

The page :func:`vddo.viz.meshcat_viz.record_html` writes replays the run with meshcat's
animator, whose clip time is the simulated time: frame k of the page is the run's sample at
t_k − t_0 = k·stride·dt, and the clip's fps is 1/(stride·dt). So frame j of a video of F frames per
second shows the animation at time j/F, for j = 0 … N − 1 with N = round(D·F), D = t_K − t_0 the
run's length [s]: the video lasts as long as the run. Each frame: ``viewer.animator.seek(j/F)``
(every track interpolated there), ``viewer.capture_image()`` (one render of the WebGL canvas,
read back as PNG in the same task, so no drawing buffer needs preserving and meshcat's control
panel, which is HTML beside the canvas, is not in the picture), decoded to W×H×3 RGB and piped to
``imageio_ffmpeg.write_frames`` (H.264 in MP4, or GIF through one palette for the whole clip).
"""

from __future__ import annotations

import base64
import contextlib
import io
import time
from collections.abc import Callable, Generator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vddo.exceptions import ConfigError
from vddo.outputs.files import atomic_path
from vddo.viz.cdp import Browser, BrowserError

FORMATS = (".mp4", ".gif")
DEFAULT_FPS = 30.0
DEFAULT_SIZE = {".mp4": (1280, 720), ".gif": (640, 360)}
"""Frame size [px] where none is given: 720p for an MP4, a quarter of that for a GIF (whose
size grows fast with its area)."""
SIZE_RANGE = (16, 4096)

# counts the page's fetches of its commands (data: URLs) and those whose bytes were handed on;
# `done` moves on in a later task, after the handler of the bytes ran (a microtask before it)
_COUNT_FETCHES = """
window.__vddo = {started: 0, done: 0};
(function () {
  const f = window.fetch.bind(window);
  window.fetch = (...args) => {
    window.__vddo.started++;
    return f(...args).then((r) => {
      const ab = r.arrayBuffer.bind(r);
      r.arrayBuffer = () => ab().then((b) => {
        setTimeout(() => window.__vddo.done++, 0);
        return b;
      });
      return r;
    });
  };
})();
"""
_READY = """
(typeof viewer !== "undefined" && document.readyState === "complete" &&
 window.__vddo.started > 0 && window.__vddo.done === window.__vddo.started &&
 viewer.animator.actions.length > 0)
"""
_TWO_FRAMES = "new Promise(r => requestAnimationFrame(() => requestAnimationFrame(() => r(1))))"


def parse_size(text: str, flag: str = "--size") -> tuple[int, int]:
    """(W, H) [px] of ``"WxH"``, each in :data:`SIZE_RANGE`."""
    w, sep, h = str(text).lower().partition("x")
    try:
        size = (int(w), int(h)) if sep else None
    except ValueError:
        size = None
    lo, hi = SIZE_RANGE
    if size is None or not all(lo <= s <= hi for s in size):
        raise ConfigError(
            f"{flag} {text!r}: give WIDTHxHEIGHT in pixels, each {lo} … {hi}, e.g. 1280x720",
            key=flag,
            value=text,
        )
    return size


def check_format(out: Path, size: tuple[int, int], flag: str = "--out") -> str:
    """The video format of ``out`` (its suffix, one of :data:`FORMATS`); an MP4's H.264 in
    4:2:0 chroma needs an even width and height."""
    suffix = Path(out).suffix.lower()
    if suffix not in FORMATS:
        raise ConfigError(
            f"{flag} {str(out)!r}: a video is written as .mp4 or .gif, not "
            f"{suffix or 'no suffix'!r}",
            key=flag,
            value=str(out),
            choices=FORMATS,
        )
    if suffix == ".mp4" and (size[0] % 2 or size[1] % 2):
        raise ConfigError(
            f"--size {size[0]}x{size[1]}: an MP4 needs an even width and height",
            key="--size",
            value=size,
        )
    return suffix


def frame_times(duration: float, fps: float) -> np.ndarray:
    """The animation times [s] of the N = max(1, round(D·F)) frames: j/F, j = 0 … N − 1."""
    n = max(1, int(round(float(duration) * float(fps))))
    return np.arange(n) / float(fps)


def _rgb(png: bytes, size: tuple[int, int]) -> np.ndarray:
    """H×W×3 uint8 of a PNG (Pillow, which matplotlib, a vddo dependency, requires)."""
    from PIL import Image

    im = Image.open(io.BytesIO(png)).convert("RGB")
    if im.size != tuple(size):  # a canvas that did not follow the page's size: never stretched
        raise BrowserError(
            f"the page's canvas is {im.size[0]}x{im.size[1]}, not {size[0]}x{size[1]}",
            method="capture_image",
            detail=im.size,
        )
    return np.asarray(im)


def render_frames(
    page: Path, times: np.ndarray, size: tuple[int, int], browser: str, timeout: float = 60.0
) -> Generator[np.ndarray, None, None]:
    """The recorded ``page`` at each animation time of ``times`` [s]: H×W×3 uint8 RGB frames of
    ``size`` = (W, H) [px], rendered by the Chromium at ``browser``."""
    with Browser(browser, size[0], size[1], timeout) as b:
        b.page("Page.addScriptToEvaluateOnNewDocument", source=_COUNT_FETCHES)
        b.open(page)
        deadline = time.monotonic() + timeout
        while not b.evaluate(_READY):
            if time.monotonic() > deadline:
                raise BrowserError(
                    f"{str(page)!r}: no meshcat animation after {timeout:g} s (not a page "
                    "written by vddo run?)",
                    method="Runtime.evaluate",
                    detail="not ready",
                )
            time.sleep(0.05)
        b.evaluate(_TWO_FRAMES, await_promise=True)  # images decoded, the first render done
        # the clock no longer moves the clip, and the page's own render loop stops: each frame
        # is rendered once, by capture_image (the loop would render every seek a second time)
        b.evaluate("viewer.animator.pause(); viewer.animate = () => {}; 1")
        for t in times:
            url = b.evaluate(f"viewer.animator.seek({float(t)!r}); viewer.capture_image()")
            if not isinstance(url, str) or "," not in url:
                raise BrowserError("the page returned no image", method="capture_image", detail=url)
            yield _rgb(base64.b64decode(url.partition(",")[2]), size)


def _writer(
    path: str, suffix: str, size: tuple[int, int], fps: float
) -> Generator[None, Any, None]:
    """imageio-ffmpeg's writer of ``path``, started (frames go in with ``send``)."""
    import imageio_ffmpeg  # type: ignore[import-untyped]  # it ships no annotations

    if suffix == ".gif":
        # one palette from the whole clip (palettegen), then each frame mapped onto it
        params: dict[str, Any] = dict(
            codec="gif",
            pix_fmt_out="pal8",
            quality=None,
            output_params=[
                "-f",
                "gif",
                "-filter_complex",
                "[0:v]split[a][b];[a]palettegen=stats_mode=diff[p];[b][p]paletteuse",
            ],
        )
    else:
        params = dict(codec="libx264", quality=8, output_params=["-f", "mp4"])
    gen = imageio_ffmpeg.write_frames(
        path, size, fps=fps, macro_block_size=1, ffmpeg_log_level="error", **params
    )
    gen.send(None)
    return gen


@dataclass
class VideoInfo:
    """What :func:`write_video` wrote: ``frames`` of ``size`` (W, H) [px] at ``fps`` [1/s],
    ``bytes`` on disk, ``seconds`` of wall time, of which ``render_seconds`` in the browser."""

    path: Path
    frames: int
    size: tuple[int, int]
    fps: float
    bytes: int
    seconds: float
    render_seconds: float

    @property
    def seconds_per_frame(self) -> float:
        return self.seconds / max(self.frames, 1)


def write_video(
    page: Path,
    out: Path,
    duration: float,
    fps: float = DEFAULT_FPS,
    size: tuple[int, int] | None = None,
    browser: str = "chromium",
    on_frame: Callable[[], None] | None = None,
    timeout: float = 60.0,
) -> VideoInfo:
    """Render the recorded ``page`` over ``duration`` [s] of its animation at ``fps`` frames per
    second (:func:`frame_times`) and write ``out`` (.mp4 or .gif, :func:`check_format`)
    atomically: encoded into a temporary file beside it, renamed in place once complete; on
    any failure nothing is left. ``on_frame()`` is called after each frame (a progress bar)."""
    if not (np.isfinite(fps) and fps > 0):
        raise ConfigError(f"--fps must be a positive number, got {fps!r}", key="--fps", value=fps)
    out = Path(out)
    suffix = Path(out).suffix.lower()
    size = size or DEFAULT_SIZE.get(suffix, DEFAULT_SIZE[".mp4"])
    check_format(out, size)
    times = frame_times(duration, fps)
    start, render, n = time.perf_counter(), 0.0, 0
    with atomic_path(out) as tmp:
        gen = _writer(str(tmp), suffix, size, fps)
        frames = render_frames(page, times, size, browser, timeout)
        try:
            while True:
                t0 = time.perf_counter()
                frame = next(frames, None)
                render += time.perf_counter() - t0
                if frame is None:
                    break
                gen.send(np.ascontiguousarray(frame))
                n += 1
                if on_frame is not None:
                    on_frame()
        except BaseException:
            with contextlib.suppress(Exception):  # ffmpeg's own complaint would hide the cause
                gen.close()
            raise
        finally:
            frames.close()  # the browser ends here, whatever happened
        gen.close()  # waits for ffmpeg to finish the file
    sec = time.perf_counter() - start
    return VideoInfo(out, n, size, float(fps), out.stat().st_size, sec, render)
