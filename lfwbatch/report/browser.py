"""Render an HTML file in real headless Chromium and report what a reader would see.

Used by the report tests (and ``docs/make_screenshots.py``): Chromium is driven over the
DevTools protocol on a pipe (``--remote-debugging-pipe``, file descriptors 3 and 4), so
nothing but the standard library is needed and no port is opened. The inspection
collects console errors and uncaught exceptions, every request for something other than
the file itself or a ``data:`` URI (a report must fetch nothing), failed loads, how many
``<img>`` decoded, the row count of each table with an id, and a screenshot.

Chromium is also told to resolve no host names, so a report that tried to fetch would
fail offline and be reported, never reach the network.
"""

from __future__ import annotations

import base64
import io
import json
import os
import select
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lfwbatch.errors import LfwError

#: Where Chromium is looked for, after ``$LFW_CHROMIUM``.
CANDIDATES: tuple[str, ...] = ("chromium", "chromium-browser", "google-chrome", "/usr/bin/chromium")

_FLAGS: tuple[str, ...] = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-dev-shm-usage",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-default-apps",
    "--disable-extensions",
    "--disable-sync",
    "--no-first-run",
    "--no-default-browser-check",
    "--hide-scrollbars",
    "--mute-audio",
    "--host-resolver-rules=MAP * ~NOTFOUND",
    "--remote-debugging-pipe",
)

#: Runs in the page after load: what was rendered.
_PROBE = """(async () => {
  const imgs = Array.from(document.images);
  await Promise.all(imgs.map(i => i.decode().catch(() => null)));
  const tables = {};
  for (const t of document.querySelectorAll('table[id]')) {
    tables[t.id] = t.tBodies.length ? t.tBodies[0].rows.length : 0;
  }
  return {
    images: imgs.length,
    images_decoded: imgs.filter(i => i.complete && i.naturalWidth > 0).length,
    svgs: document.querySelectorAll('svg').length,
    tables: tables,
    title: document.title,
    body_attributes: Object.fromEntries(Array.from(document.body.attributes).map(a => [a.name, a.value])),
    height: Math.ceil(document.documentElement.scrollHeight),
  };
})()"""


def find_chromium() -> str | None:
    """Path of a Chromium executable (``$LFW_CHROMIUM`` first), or None."""
    override = os.environ.get("LFW_CHROMIUM")
    if override:
        return override if Path(override).exists() else None
    for name in CANDIDATES:
        found = shutil.which(name)
        if found:
            return found
    return None


@dataclass(frozen=True)
class PageInspection:
    """What Chromium saw when it rendered a page."""

    url: str
    console_errors: tuple[str, ...]
    requests: tuple[str, ...]  # every URL fetched other than the page itself and data: URIs
    failed_requests: tuple[str, ...]
    images: int
    images_decoded: int
    tables: dict[str, int]  # table id → rows in its first tbody
    title: str
    body_attributes: dict[str, str]
    page_height_px: int
    screenshot_png: bytes = field(repr=False)
    evaluated: Any = None  # the value of ``inspect_page(evaluate=...)``, JSON-decoded

    @property
    def foreground_share(self) -> float:
        """Share of the screenshot's pixels that differ from its background colour."""
        return foreground_share(self.screenshot_png)

    def problems(
        self,
        tables: dict[str, int] | None = None,
        images: int | None = None,
        min_foreground: float = 0.25,
    ) -> list[str]:
        """Everything wrong with the page, as sentences (empty: all good).

        ``tables`` table id → expected row count; ``images`` the number of plots the
        page holds (all must decode); ``min_foreground`` the least share of the
        screenshot that must be something other than background.
        """
        out = [f"console error: {m}" for m in self.console_errors]
        out += [f"request made (a report must fetch nothing): {u}" for u in self.requests]
        out += [f"request failed: {u}" for u in self.failed_requests]
        if self.images_decoded < self.images:
            out.append(f"only {self.images_decoded} of {self.images} images decoded")
        if images is not None and self.images != images:
            out.append(f"page holds {self.images} images, expected {images}")
        for table_id, rows in (tables or {}).items():
            got = self.tables.get(table_id)
            if got != rows:
                out.append(f"table #{table_id} has {got} rows, expected {rows}")
        share = self.foreground_share
        if share < min_foreground:
            out.append(
                f"screenshot is mostly background: {share:.1%} foreground < {min_foreground:.0%}"
            )
        return out


def foreground_share(png: bytes, tolerance: int = 10) -> float:
    """Share of pixels farther than ``tolerance`` (any channel, 0–255) from the commonest colour."""
    from PIL import Image

    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int32)
    packed = (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]
    mode = int(np.argmax(np.bincount(packed.ravel(), minlength=1 << 24)))
    background = np.array([(mode >> 16) & 255, (mode >> 8) & 255, mode & 255])
    far = np.abs(rgb - background).max(axis=-1) > tolerance
    return float(far.mean())


def inspect_page(
    path: str | Path,
    width: int = 1400,
    height: int = 3000,
    full_page: bool = False,
    timeout_s: float = 60.0,
    chromium: str | None = None,
    evaluate: str | None = None,
) -> PageInspection:
    """Load ``path`` in headless Chromium at ``width``×``height`` CSS px and inspect it.

    ``full_page`` captures the whole page height (up to 16 000 px) instead of the window.
    ``evaluate`` is a JavaScript expression run after the screenshot (for example clicks
    on a table heading); its JSON-able value is returned as ``evaluated``.
    """
    exe = chromium or find_chromium()
    if exe is None:
        raise LfwError(
            "Chromium not found; install Debian's `chromium` package or set LFW_CHROMIUM"
        )
    url = Path(path).resolve().as_uri()
    with (
        tempfile.TemporaryDirectory(prefix="lfw-chromium-") as profile,
        _Chromium(exe, profile) as cdp,
    ):
        session = cdp.open_page()
        cdp.call(
            "Emulation.setDeviceMetricsOverride",
            {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
            session,
        )
        cdp.call("Page.navigate", {"url": url}, session)
        cdp.wait_for("Page.loadEventFired", session, timeout_s)
        probe = cdp.call(
            "Runtime.evaluate",
            {"expression": _PROBE, "awaitPromise": True, "returnByValue": True},
            session,
            timeout_s,
        )
        if "exceptionDetails" in probe:
            raise LfwError(f"page probe failed in {url}: {probe['exceptionDetails'].get('text')}")
        info = probe["result"]["value"]
        if full_page:
            tall = max(height, min(int(info["height"]), 16000))
            cdp.call(
                "Emulation.setDeviceMetricsOverride",
                {"width": width, "height": tall, "deviceScaleFactor": 1, "mobile": False},
                session,
            )
        shot = cdp.call("Page.captureScreenshot", {"format": "png"}, session, timeout_s)
        evaluated = None
        if evaluate is not None:
            res = cdp.call(
                "Runtime.evaluate",
                {"expression": evaluate, "awaitPromise": True, "returnByValue": True},
                session,
                timeout_s,
            )
            if "exceptionDetails" in res:
                raise LfwError(f"script failed in {url}: {res['exceptionDetails'].get('text')}")
            evaluated = res["result"].get("value")
        cdp.drain(0.2)
        events = cdp.events
    console, requests, failed = _digest(events, url)
    return PageInspection(
        url=url,
        console_errors=tuple(console),
        requests=tuple(requests),
        failed_requests=tuple(failed),
        images=int(info["images"]),
        images_decoded=int(info["images_decoded"]),
        tables={k: int(v) for k, v in info["tables"].items()},
        title=str(info["title"]),
        body_attributes=dict(info["body_attributes"]),
        page_height_px=int(info["height"]),
        screenshot_png=base64.b64decode(shot["data"]),
        evaluated=evaluated,
    )


def _digest(events: list[dict], url: str) -> tuple[list[str], list[str], list[str]]:
    console, requests, failed, urls = [], [], [], {}
    for ev in events:
        method, p = ev.get("method"), ev.get("params", {})
        if method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            console.append(
                " ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", []))
            )
        elif method == "Runtime.exceptionThrown":
            d = p.get("exceptionDetails", {})
            console.append(d.get("exception", {}).get("description") or d.get("text", "exception"))
        elif method == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            e = p["entry"]
            console.append(f"{e.get('source')}: {e.get('text')} {e.get('url', '')}".strip())
        elif method == "Network.requestWillBeSent":
            u = p.get("request", {}).get("url", "")
            urls[p.get("requestId")] = u
            if u != url and not u.startswith("data:"):
                requests.append(u)
        elif method == "Network.loadingFailed":
            u = urls.get(p.get("requestId"), p.get("requestId"))
            failed.append(f"{u} ({p.get('errorText')})")
    return console, requests, failed


class _Chromium:
    """A headless Chromium with a DevTools-protocol pipe; a context manager."""

    def __init__(self, exe: str, profile: str):
        self.exe, self.profile = exe, profile
        self.events: list[dict] = []
        self._buf = b""
        self._id = 0

    def __enter__(self) -> _Chromium:
        to_child_r, self._w = os.pipe()
        self._r, from_child_w = os.pipe()

        def child_fds() -> None:  # runs in the child before exec: pipe ends onto fds 3 and 4
            a, b = os.dup(to_child_r), os.dup(from_child_w)
            os.dup2(a, 3)
            os.dup2(b, 4)

        self.proc = subprocess.Popen(
            [self.exe, *_FLAGS, f"--user-data-dir={self.profile}", "about:blank"],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            preexec_fn=child_fds,
            pass_fds=(3, 4),
        )
        os.close(to_child_r)
        os.close(from_child_w)
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if self.proc.poll() is None:
                self._send("Browser.close", {}, None)
                self.proc.wait(timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.kill()
            self.proc.wait(timeout=10)
        finally:
            os.close(self._w)
            os.close(self._r)

    def _send(self, method: str, params: dict, session: str | None) -> int:
        self._id += 1
        msg: dict[str, Any] = {"id": self._id, "method": method, "params": params}
        if session:
            msg["sessionId"] = session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        return self._id

    def _recv(self, deadline: float) -> dict | None:
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            ready, _, _ = select.select([self._r], [], [], left)
            if not ready:
                return None
            chunk = os.read(self._r, 1 << 20)
            if not chunk:
                raise LfwError("Chromium closed the DevTools pipe (did it crash?)")
            self._buf += chunk
        raw, self._buf = self._buf.split(b"\0", 1)
        return json.loads(raw)

    def call(
        self,
        method: str,
        params: dict | None = None,
        session: str | None = None,
        timeout_s: float = 30.0,
    ) -> dict:
        """Send a command and return its result, keeping events that arrive meanwhile."""
        msg_id = self._send(method, params or {}, session)
        deadline = time.monotonic() + timeout_s
        while True:
            msg = self._recv(deadline)
            if msg is None:
                raise LfwError(f"Chromium did not answer {method} within {timeout_s:g} s")
            if msg.get("id") == msg_id:
                if "error" in msg:
                    raise LfwError(f"Chromium refused {method}: {msg['error'].get('message')}")
                return msg.get("result", {})
            if "method" in msg:
                self.events.append(msg)

    def wait_for(self, event: str, session: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        if any(e.get("method") == event and e.get("sessionId") == session for e in self.events):
            return
        while True:
            msg = self._recv(deadline)
            if msg is None:
                raise LfwError(f"page did not fire {event} within {timeout_s:g} s")
            if "method" in msg:
                self.events.append(msg)
                if msg["method"] == event and msg.get("sessionId") == session:
                    return

    def drain(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while (msg := self._recv(deadline)) is not None:
            if "method" in msg:
                self.events.append(msg)

    def open_page(self) -> str:
        target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = self.call("Target.attachToTarget", {"targetId": target, "flatten": True})[
            "sessionId"
        ]
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.call(f"{domain}.enable", {}, session)
        return session
