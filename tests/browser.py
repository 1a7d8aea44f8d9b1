"""Real-browser helper: serve an .rrd with ``rerun --serve-web`` and screenshot it in Chromium.

Headless Debian Chromium on the software rasterizer, driven over the DevTools protocol
(``Page.captureScreenshot`` after the viewer has rendered; Chromium's own --screenshot fires
too early). Only loopback addresses are used. Chromium is installed with apt-get if missing.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Callable
from contextlib import closing
from pathlib import Path
from typing import Any

import numpy as np
import websocket
from PIL import Image

RERUN = Path(sys.executable).with_name("rerun")
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1600,1000",
]
MAX_RENDER_WAIT_S = 600.0  # s at most for the viewer to start and draw what is waited for (at
# load 13-18 the synthetic recording took 274 s to draw): a bound on a condition, not a pause
RETRY_PERIOD_S = 5.0  # s between screenshots while the predicate refuses them
POLL_PERIOD_S = 0.5  # s between checks that the viewer's app has started
APP_STARTED_JS = "window._handle !== undefined"  # the viewer's index.html sets it in on_app_started
MIN_DRAWN_FRACTION = 0.005  # of the pixels away from the page's one background colour: the app drew
CALL_TIMEOUT_S = 300.0  # s a DevTools command may take (a screenshot while software GL draws, load 8)
RECV_SLICE_S = 0.5  # s: the longest single socket wait
STARTUP_TIMEOUT_S = 30.0


def ensure_chromium() -> str:
    """The chromium executable, installed from Debian's packages if missing (needs root)."""
    exe = shutil.which("chromium")
    if exe:
        return exe
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    subprocess.run(["apt-get", "update", "-qq"], check=True, env=env, timeout=600)
    subprocess.run(
        ["apt-get", "install", "-y", "-qq", "chromium"],
        check=True,
        env=env,
        timeout=1200,
        stdout=subprocess.DEVNULL,
    )
    exe = shutil.which("chromium")
    if not exe:
        raise RuntimeError("chromium is not installed and apt-get could not install it")
    return exe


def kill_group(proc: subprocess.Popen[Any], sig: int = signal.SIGKILL) -> None:
    """Signal a process started with start_new_session=True and all its children, then reap it.

    ``.venv/bin/rerun`` is a Python wrapper that runs the real binary as a child, so killing
    the wrapper alone would leave the server running.
    """
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)


def free_port() -> int:
    with closing(socket.socket(socket.AF_INET, socket.SOCK_STREAM)) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_http(url: str, timeout_s: float = STARTUP_TIMEOUT_S) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            with urllib.request.urlopen(url, timeout=2):
                return
        except OSError:
            time.sleep(0.2)
    raise TimeoutError(f"{url} did not answer within {timeout_s} s")


class DevTools:
    """A minimal DevTools-protocol client over one page's WebSocket."""

    def __init__(self, ws_url: str) -> None:
        self.ws = websocket.create_connection(ws_url, timeout=STARTUP_TIMEOUT_S, suppress_origin=True)
        self._id = 0
        self.events: list[dict[str, Any]] = []

    def call(self, method: str, timeout_s: float = CALL_TIMEOUT_S, **params: Any) -> dict[str, Any]:
        """Send one command and wait (up to ``timeout_s``) for its answer, keeping the events."""
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        end = time.monotonic() + timeout_s
        while True:
            msg = self._recv(end)
            if msg is None:
                raise TimeoutError(f"DevTools {method}: no answer within {timeout_s:g} s")
            if msg.get("id") == self._id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return dict(msg.get("result", {}))
            self.events.append(msg)

    def _recv(self, end: float) -> dict[str, Any] | None:
        """The next message, or None once ``end`` (monotonic) passes: a busy browser (software
        GL drawing on a loaded machine) may be silent for a long while, which is not an error."""
        while time.monotonic() < end:
            self.ws.settimeout(min(RECV_SLICE_S, max(end - time.monotonic(), 0.01)))
            try:
                return dict(json.loads(self.ws.recv()))
            except websocket.WebSocketTimeoutException:
                continue
        return None

    def evaluate(self, expression: str) -> Any:
        """The value of a JavaScript expression in the page."""
        return self.call("Runtime.evaluate", expression=expression, returnByValue=True)["result"].get("value")

    def pump(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (msg := self._recv(end)) is not None:
            self.events.append(msg)

    def console_errors(self) -> list[str]:
        out = []
        for e in self.events:
            if e.get("method") == "Runtime.exceptionThrown":
                out.append(json.dumps(e["params"]["exceptionDetails"])[:500])
            elif e.get("method") == "Runtime.consoleAPICalled" and e["params"].get("type") == "error":
                out.append(
                    " ".join(str(a.get("value", a.get("description", ""))) for a in e["params"]["args"])
                )
            elif e.get("method") == "Log.entryAdded" and e["params"]["entry"].get("level") == "error":
                out.append(e["params"]["entry"].get("text", ""))
        return out

    def close(self) -> None:
        self.ws.close()


def viewer_drawn(png: Path) -> bool:
    """The page is more than its background: at least MIN_DRAWN_FRACTION of the pixels differ
    from the most common colour (a page before the app's first frame is one colour)."""
    rgb = np.asarray(Image.open(png).convert("RGB"), dtype=np.uint32).reshape(-1, 3)
    packed = (rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2]
    _, counts = np.unique(packed, return_counts=True)
    return bool(1.0 - counts.max() / len(packed) >= MIN_DRAWN_FRACTION)


def screenshot(
    rrd: Path | None, png: Path, log_dir: Path, until: Callable[[Path], bool] | None = None
) -> list[str]:
    """Serve ``rrd`` (or nothing: the empty viewer), render it, save ``png``; return console errors.

    Waits on conditions, each bounded by MAX_RENDER_WAIT_S from the navigation: the viewer's
    app has started (its page says so), then screenshots are retaken every RETRY_PERIOD_S until
    ``until`` accepts one (by default ``viewer_drawn``: the app has drawn its frame). The viewer
    streams the recording in before drawing it, which takes longer on a loaded machine. The
    last screenshot is kept when the bound passes, for the caller's assertions to name what
    is missing.
    """
    chromium = ensure_chromium()
    web_port, grpc_port, dbg_port = free_port(), free_port(), free_port()
    env = dict(os.environ, XDG_CONFIG_HOME=str(log_dir / "xdg"))
    args = [
        str(RERUN),
        "--serve-web",
        "--bind",
        "127.0.0.1",
        "--web-viewer-port",
        str(web_port),
        "--port",
        str(grpc_port),
    ] + ([str(rrd)] if rrd else [])
    server = subprocess.Popen(
        args,
        stdout=open(log_dir / "rerun.log", "w"),
        stderr=subprocess.STDOUT,
        env=env,
        start_new_session=True,
    )
    profile = tempfile.mkdtemp(prefix="chromium_", dir=log_dir)
    browser = None
    try:
        wait_http(f"http://127.0.0.1:{web_port}/")
        browser = subprocess.Popen(
            [
                chromium,
                *CHROMIUM_FLAGS,
                f"--user-data-dir={profile}",
                f"--remote-debugging-port={dbg_port}",
                "about:blank",
            ],
            stdout=open(log_dir / "chromium.log", "w"),
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        wait_http(f"http://127.0.0.1:{dbg_port}/json/version")
        with urllib.request.urlopen(f"http://127.0.0.1:{dbg_port}/json/list", timeout=10) as r:
            pages = [p for p in json.loads(r.read()) if p.get("type") == "page"]
        dt = DevTools(pages[0]["webSocketDebuggerUrl"])
        try:
            dt.call("Runtime.enable")
            dt.call("Log.enable")
            dt.call("Page.enable")
            url = f"http://127.0.0.1:{web_port}/"
            if rrd:
                url += f"?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc_port}%2Fproxy"
            dt.call("Page.navigate", url=url)
            deadline = time.monotonic() + MAX_RENDER_WAIT_S
            while not dt.evaluate(APP_STARTED_JS):
                if time.monotonic() > deadline:
                    errors = dt.console_errors()
                    raise TimeoutError(f"the Rerun viewer did not start in {MAX_RENDER_WAIT_S:g} s: {errors}")
                dt.pump(POLL_PERIOD_S)
            accept = until or viewer_drawn
            while True:
                shot = dt.call("Page.captureScreenshot", format="png")
                png.write_bytes(base64.b64decode(shot["data"]))
                if accept(png) or time.monotonic() > deadline:
                    return dt.console_errors()
                dt.pump(RETRY_PERIOD_S)
        finally:
            dt.close()
    finally:
        for proc in (browser, server):
            if proc is not None:
                kill_group(proc)
        shutil.rmtree(profile, ignore_errors=True)
