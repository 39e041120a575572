"""Open a page in headless Chromium, wait for meshcat to draw it, take a screenshot, and
collect what the page logged (console errors, uncaught exceptions) over the DevTools protocol.

Used by the browser test and by ``experiments/viz_screenshots.py`` (the README images). Chromium
runs with software WebGL (SwiftShader) and a fresh profile, so it needs no display or GPU.
"""

from __future__ import annotations

import asyncio
import base64
import itertools
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path

FLAGS = ("--headless", "--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
         "--disable-gpu-sandbox", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         "--hide-scrollbars", "--mute-audio")
"""Headless Chromium with software WebGL and no network chatter."""
CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")

MESH_COUNT_JS = ("(() => { if (typeof viewer === 'undefined') return -1; let n = 0; "
                 "viewer.scene.traverse(o => { if (o.isMesh || o.isLine) n++; }); return n; })()")
"""How many meshes and lines meshcat's scene holds (-1 before the viewer exists)."""


def find_chromium() -> str | None:
    """Path of a Chromium (or Chrome) executable, or None."""
    for name in CANDIDATES:
        path = shutil.which(name)
        if path:
            return path
    return None


@dataclass
class Capture:
    """One page load."""

    png: bytes
    """The screenshot."""
    errors: list[str] = field(default_factory=list)
    """console.error / console.assert messages, uncaught exceptions, error log entries (a
    missing favicon.ico aside)."""
    messages: list[str] = field(default_factory=list)
    """Every console message, as 'level: text'."""
    objects: int = 0
    """Meshes and lines in meshcat's scene when the screenshot was taken."""


def capture(url: str, width: int = 1000, height: int = 700, timeout: float = 60.0,
            settle: float = 1.0, seek: float | None = None,
            chromium: str | None = None) -> Capture:
    """Load ``url`` (``file://...`` or ``http://...``), wait until meshcat's scene stops growing
    for ``settle`` s, optionally pause its animation at ``seek`` s, and take a screenshot."""
    exe = chromium or find_chromium()
    if exe is None:
        raise RuntimeError("no Chromium found (looked for " + ", ".join(CANDIDATES) + ")")
    with tempfile.TemporaryDirectory(prefix="cspace-geodesic-chromium-") as profile:
        proc = subprocess.Popen([exe, *FLAGS, f"--user-data-dir={profile}",
                                 "--remote-debugging-port=0", f"--window-size={width},{height}",
                                 "about:blank"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)
        try:
            port = _devtools_port(Path(profile), proc, timeout)
            ws_url = _page_socket(port, timeout)
            return asyncio.run(_drive(ws_url, url, width, height, timeout, settle, seek))
        finally:
            _stop_group(proc)


def _stop_group(proc: subprocess.Popen) -> None:
    """End Chromium and every process it started (its own session: renderer, GPU and zygote
    helpers), so that none still writes into the profile folder while it is removed."""
    for sig, wait in ((signal.SIGTERM, 10.0), (signal.SIGKILL, None)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(wait)
        except subprocess.TimeoutExpired:
            continue
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:  # helpers outlive the main process for a moment
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)


def _devtools_port(profile: Path, proc: subprocess.Popen, timeout: float) -> int:
    marker = profile / "DevToolsActivePort"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"chromium exited with code {proc.returncode} at start-up")
        if marker.is_file():
            lines = marker.read_text().split()
            if lines:
                return int(lines[0])
        time.sleep(0.05)
    raise RuntimeError(f"chromium did not open its DevTools port within {timeout} s")


def _page_socket(port: int, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as r:
            pages = [t for t in json.load(r) if t.get("type") == "page"]
        if pages:
            return pages[0]["webSocketDebuggerUrl"]
        time.sleep(0.05)
    raise RuntimeError("chromium opened no page")


async def _drive(ws_url: str, url: str, width: int, height: int, timeout: float,
                 settle: float, seek: float | None) -> Capture:
    from tornado.websocket import websocket_connect

    conn = await websocket_connect(ws_url, max_message_size=256 * 2**20)
    ids = itertools.count(1)
    out = Capture(png=b"")
    loaded = asyncio.Event()

    def note(msg: dict) -> None:
        method, p = msg.get("method"), msg.get("params", {})
        if method == "Runtime.consoleAPICalled":
            text = " ".join(str(a.get("value", a.get("description", ""))) for a in p["args"])
            out.messages.append(f"{p['type']}: {text}")
            if p["type"] in ("error", "assert"):
                out.errors.append(f"console.{p['type']}: {text}")
        elif method == "Runtime.exceptionThrown":
            d = p["exceptionDetails"]
            out.errors.append("uncaught: " + d.get("exception", {}).get("description",
                                                                          d.get("text", "")))
        elif method == "Log.entryAdded" and p["entry"]["level"] == "error":
            entry = p["entry"]
            if not entry.get("url", "").endswith("/favicon.ico"):  # browsers ask for it anyway
                out.errors.append(f"log ({entry.get('source')}): {entry['text']} "
                                  f"{entry.get('url', '')}".rstrip())
        elif method == "Page.loadEventFired":
            loaded.set()

    async def call(method: str, **params: object) -> dict:
        n = next(ids)
        await conn.write_message(json.dumps({"id": n, "method": method, "params": params}))
        while True:
            raw = await asyncio.wait_for(conn.read_message(), timeout)
            if raw is None:
                raise RuntimeError("chromium closed the DevTools connection")
            msg = json.loads(raw)
            if msg.get("id") == n:
                if "error" in msg:
                    raise RuntimeError(f"DevTools {method}: {msg['error']}")
                return msg.get("result", {})
            note(msg)

    async def evaluate(expression: str) -> object:
        result = await call("Runtime.evaluate", expression=expression, returnByValue=True)
        return result.get("result", {}).get("value")

    try:
        for domain in ("Runtime", "Log", "Page"):
            await call(f"{domain}.enable")
        await call("Emulation.setDeviceMetricsOverride", width=width, height=height,
                   deviceScaleFactor=1, mobile=False)
        await call("Page.navigate", url=url)
        deadline = time.monotonic() + timeout
        while not loaded.is_set():
            if time.monotonic() > deadline:
                raise RuntimeError(f"{url} did not finish loading within {timeout} s")
            await call("Runtime.evaluate", expression="1")  # pumps events
            await asyncio.sleep(0.05)
        last, stable_since = -2, time.monotonic()
        while time.monotonic() < deadline:
            count = await evaluate(MESH_COUNT_JS)
            if count != last:
                last, stable_since = count, time.monotonic()
            elif isinstance(count, int) and count > 0 and \
                    time.monotonic() - stable_since >= settle:
                break
            await asyncio.sleep(0.1)
        out.objects = int(last) if isinstance(last, int) else 0
        if seek is not None:
            await evaluate(f"viewer.animator.pause(); viewer.animator.seek({float(seek)}); 1")
            await asyncio.sleep(0.3)
        await evaluate("viewer.set_dirty(); 1")
        await asyncio.sleep(0.3)
        shot = await call("Page.captureScreenshot", format="png")
        out.png = base64.b64decode(shot["data"])
    finally:
        conn.close()
    return out
