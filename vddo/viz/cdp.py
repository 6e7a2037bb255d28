"""A headless Chromium driven over the DevTools protocol, standard library only.

Chromium started with ``--remote-debugging-pipe`` reads protocol commands on its file descriptor
3 and writes replies and events on 4, each message a JSON object ended by a NUL byte. No port is
opened (nothing listens on any interface, unlike ``--remote-debugging-port``), and no WebSocket
client is needed. :class:`Browser` starts it, opens one page (a target in "flat" session mode,
so page commands carry a ``sessionId``) and evaluates JavaScript in it.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import select
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from vddo.exceptions import ConfigError, NotSupportedError, VddoError

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")
"""Names looked up on PATH, in this order, where no browser is given."""

INSTALL_HINT = (
    "no Chromium found: install one (Debian/Ubuntu: apt-get install chromium) or give its path "
    "with --browser PATH"
)

# WebGL on a machine without a GPU: SwiftShader, Chromium's software renderer (newer Chromium
# wants it asked for explicitly); no background traffic, no first-run dialogs
_FLAGS = (
    "--headless=new",
    "--remote-debugging-pipe",
    "--disable-gpu",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-default-apps",
    "--disable-extensions",
    "--disable-sync",
    "--hide-scrollbars",
    "--mute-audio",
    "--no-first-run",
    "--no-default-browser-check",
)


def find_browser(given: str | None = None) -> str:
    """The browser executable: ``given`` (a path or a name on PATH) or the first of
    :data:`BROWSERS` on PATH. Raises :class:`NotSupportedError` (the message says how to install
    one) where there is none."""
    if given:
        found = shutil.which(given)
        if found is None:
            raise ConfigError(
                f"--browser {given!r} is not an executable file (or a name on PATH)", value=given
            )
        return found
    for name in BROWSERS:
        found = shutil.which(name)
        if found:
            return found
    raise NotSupportedError(INSTALL_HINT, choices=BROWSERS)


class BrowserError(VddoError):
    """The browser exited, timed out or answered a command with an error (fields: ``method``,
    the command; ``detail``, what it said)."""


def _child_fds(rd: int, wr: int) -> Callable[[], None]:
    """The child's fds 3 (commands in) and 4 (replies out), set up between fork and exec: both
    copied above 9 first (closed at exec), so that neither dup2 overwrites the other. The
    copies on 3 and 4 are inheritable; every other fd of this process is not (PEP 446), so the
    browser gets these two and the standard streams only."""

    def setup() -> None:
        hi_r = fcntl.fcntl(rd, fcntl.F_DUPFD_CLOEXEC, 10)
        hi_w = fcntl.fcntl(wr, fcntl.F_DUPFD_CLOEXEC, 10)
        os.dup2(hi_r, 3)
        os.dup2(hi_w, 4)

    return setup


class Browser:
    """A headless Chromium with one page of ``width`` × ``height`` CSS pixels at device scale 1
    (a canvas filling the page has that many pixels). Use as a context manager: the browser
    and its temporary profile are removed on exit. ``timeout`` [s] bounds each command."""

    def __init__(self, executable: str, width: int, height: int, timeout: float = 60.0):
        self.timeout = float(timeout)
        self._id = 0
        self._buf = b""
        self.events: list[dict] = []
        self._profile = tempfile.mkdtemp(prefix="vddo-chromium-")
        to_r, self._to = os.pipe()  # we write commands, it reads them on its fd 3
        self._from, from_w = os.pipe()  # it writes on its fd 4, we read
        flags = [*_FLAGS, f"--user-data-dir={self._profile}", f"--window-size={width},{height}"]
        if hasattr(os, "geteuid") and os.geteuid() == 0:
            flags.append("--no-sandbox")  # Chromium refuses to start its sandbox as root
        try:
            self.proc = subprocess.Popen(
                [executable, *flags, "about:blank"],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                close_fds=False,  # pass_fds would need 3 and 4 open here already
                preexec_fn=_child_fds(to_r, from_w),
                start_new_session=True,
            )
        except OSError as e:
            self._close_fds(self._to, self._from)
            self._cleanup()
            raise BrowserError(
                f"cannot start {executable!r}: {e}", method=None, detail=str(e)
            ) from None
        finally:
            self._close_fds(to_r, from_w)  # the child holds its own copies
        try:
            target = self.call("Target.createTarget", url="about:blank")["targetId"]
            self.session = self.call("Target.attachToTarget", targetId=target, flatten=True)[
                "sessionId"
            ]
            self.page(
                "Emulation.setDeviceMetricsOverride",
                width=int(width),
                height=int(height),
                deviceScaleFactor=1,
                mobile=False,
            )
            self.page("Page.enable")
        except BaseException:
            self.close()
            raise

    # --- the protocol ---------------------------------------------------------------------------
    def call(self, method: str, session: str | None = None, **params: Any) -> dict:
        """Send one command (to the page's session where given) and return its result; events
        that arrive meanwhile are kept in :attr:`events`."""
        self._id += 1
        msg: dict = {"id": self._id, "method": method, "params": params}
        if session is not None:
            msg["sessionId"] = session
        data = json.dumps(msg).encode() + b"\0"
        try:
            while data:
                data = data[os.write(self._to, data) :]
        except OSError as e:
            raise self._died(method, str(e)) from None
        while True:
            reply = self._read(method)
            if reply.get("id") == self._id:
                if "error" in reply:
                    err = reply["error"]
                    raise BrowserError(
                        f"the browser refused {method}: {err.get('message')}",
                        method=method,
                        detail=err,
                    )
                return reply.get("result", {})
            if "method" in reply:
                self.events.append(reply)

    def page(self, method: str, **params: Any) -> dict:
        return self.call(method, self.session, **params)

    def _read(self, method: str) -> dict:
        deadline = time.monotonic() + self.timeout
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._from], [], [], left)[0]:
                raise BrowserError(
                    f"the browser did not answer {method} within {self.timeout:g} s",
                    method=method,
                    detail="timeout",
                )
            chunk = os.read(self._from, 1 << 20)
            if not chunk:
                raise self._died(method, "closed its pipe")
            self._buf += chunk
        line, _, self._buf = self._buf.partition(b"\0")
        return json.loads(line)

    def _died(self, method: str, why: str) -> BrowserError:
        code = self.proc.poll()
        state = f"exited with code {code}" if code is not None else why
        return BrowserError(f"the browser {state} during {method}", method=method, detail=why)

    # --- what the video needs -------------------------------------------------------------------
    def open(self, path: Path) -> None:
        """Load the local file ``path`` and wait for its load event."""
        self.events.clear()
        self.page("Page.navigate", url=Path(path).resolve().as_uri())
        deadline = time.monotonic() + self.timeout
        while not any(e.get("method") == "Page.loadEventFired" for e in self.events):
            if time.monotonic() > deadline:
                raise BrowserError(
                    f"{str(path)!r} did not load within {self.timeout:g} s",
                    method="Page.navigate",
                    detail="timeout",
                )
            self.events.append(self._read("Page.loadEventFired"))

    def evaluate(self, expression: str, await_promise: bool = False) -> Any:
        """The value of a JavaScript ``expression`` in the page (a promise awaited where asked);
        an exception thrown in the page is a :class:`BrowserError`."""
        r = self.page(
            "Runtime.evaluate",
            expression=expression,
            returnByValue=True,
            awaitPromise=await_promise,
        )
        if "exceptionDetails" in r:
            d = r["exceptionDetails"]
            why = d.get("exception", {}).get("description") or d.get("text")
            raise BrowserError(
                f"the page threw: {' '.join(str(why).split())[:300]}",
                method="Runtime.evaluate",
                detail=why,
            )
        return r.get("result", {}).get("value")

    # --- the end --------------------------------------------------------------------------------
    def close(self) -> None:
        with contextlib.suppress(BrowserError, OSError, ValueError):
            if self.proc.poll() is None:
                self.call("Browser.close")
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(timeout=10)
        if self.proc.poll() is None:
            # this browser and its helpers only: the process group it was started in
            with contextlib.suppress(OSError):
                os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        self._close_fds(self._to, self._from)
        self._cleanup()

    @staticmethod
    def _close_fds(*fds: int) -> None:
        for fd in fds:
            with contextlib.suppress(OSError):
                os.close(fd)

    def _cleanup(self) -> None:
        shutil.rmtree(self._profile, ignore_errors=True)

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
