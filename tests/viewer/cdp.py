"""A minimal Chrome DevTools Protocol client: headless Chromium, real time, screenshots.

Only the standard library and ``websockets`` (a viser dependency). Chromium is
started with ``--remote-debugging-port=0`` on loopback; its page target is found
through ``/json/list``; ``Page.captureScreenshot`` returns a PNG.
"""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import subprocess
import tempfile
import time
import urllib.request

from websockets.sync.client import connect

FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader",
         "--enable-unsafe-swiftshader", "--disable-background-networking",
         "--disable-component-update", "--no-first-run", "--hide-scrollbars", "--mute-audio",
         "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0")


class Browser:
    """Headless Chromium showing one page; use as a context manager."""

    def __init__(self, chromium: str, url: str, *, width=1280, height=800, timeout=20.0):
        self._profile = tempfile.mkdtemp(prefix="robolang-chromium-")
        self.proc = subprocess.Popen(
            [chromium, *FLAGS, f"--user-data-dir={self._profile}",
             f"--window-size={width},{height}", url],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        self.timeout = timeout
        port = self._devtools_port()
        self.ws = connect(self._page_ws(port, url), max_size=64 << 20, open_timeout=timeout)
        self._id = 0
        self.call("Emulation.setDeviceMetricsOverride", width=width, height=height,
                  deviceScaleFactor=1, mobile=False)

    def _devtools_port(self) -> int:
        end = time.monotonic() + self.timeout
        for raw in self.proc.stderr:  # "DevTools listening on ws://127.0.0.1:PORT/devtools/..."
            m = re.search(rb"DevTools listening on ws://[^:]+:(\d+)/", raw)
            if m:
                return int(m.group(1))
            if time.monotonic() > end:
                break
        raise RuntimeError("chromium did not open its DevTools port")

    def _page_ws(self, port: int, url: str) -> str:
        end = time.monotonic() + self.timeout
        while time.monotonic() < end:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as r:
                pages = [t for t in json.load(r) if t.get("type") == "page"]
            if pages:
                return pages[0]["webSocketDebuggerUrl"]
            time.sleep(0.1)
        raise RuntimeError("chromium opened no page")

    def call(self, method: str, **params) -> dict:
        """Send one CDP command and return its result (events in between are skipped)."""
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        end = time.monotonic() + self.timeout
        while True:
            msg = json.loads(self.ws.recv(timeout=max(end - time.monotonic(), 0.01)))
            if msg.get("id") == self._id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})

    def evaluate(self, expression: str):
        return self.call("Runtime.evaluate", expression=expression,
                         returnByValue=True)["result"].get("value")

    def click_at(self, x: float, y: float) -> None:
        """A left mouse click at page coordinates (CSS pixels)."""
        for kind in ("mousePressed", "mouseReleased"):
            self.call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left",
                      clickCount=1)

    def text_centre(self, text: str):
        """Centre ``(x, y)`` of the first visible text node equal to ``text``, or None."""
        return self.evaluate(
            "(() => { const w = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);"
            " while (w.nextNode()) { const n = w.currentNode;"
            f"  if (n.textContent.trim() === {text!r}) {{"
            "   const r = n.parentElement.getBoundingClientRect();"
            "   if (r.width > 0) return [r.x + r.width / 2, r.y + r.height / 2]; } }"
            " return null; })()")

    def click_text(self, text: str) -> bool:
        """Click the first visible text ``text``; False when there is none."""
        xy = self.text_centre(text)
        if xy is not None:
            self.click_at(*xy)
        return xy is not None

    def screenshot(self, path: str | None = None) -> bytes:
        png = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        if path:
            with open(path, "wb") as fh:
                fh.write(png)
        return png

    def close(self) -> None:
        try:
            self.ws.close()
        finally:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
            for _ in range(20):  # chromium's helper processes may still be writing
                shutil.rmtree(self._profile, ignore_errors=True)
                if not os.path.exists(self._profile):
                    break
                time.sleep(0.1)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
