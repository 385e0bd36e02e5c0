# SPDX-License-Identifier: Apache-2.0
"""Open an HTML report in headless Chromium and report what rendered and what went wrong.

Chromium is driven through the DevTools protocol over ``--remote-debugging-pipe``:
JSON messages separated by NUL bytes on file descriptors 3 (commands in) and 4
(replies and events out), so no websocket client is needed.  :func:`open_reports`
loads each page, collects every console error, uncaught exception and failed load,
then waits until each Bokeh root (``div[data-root-id]``) holds a drawn canvas.
"""

from __future__ import annotations

import json
import os
import select
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# Counts each figure root whose views (inside shadow roots) hold a canvas with a
# size, and each embedded image that decoded; polls until every root has drawn.
_RENDERED_JS = """
new Promise((resolve) => {
  const canvases = (node) => {
    let n = 0;
    const walk = (el) => {
      if (el.tagName === 'CANVAS' && el.width > 0 && el.height > 0) n += 1;
      if (el.shadowRoot) for (const c of el.shadowRoot.children) walk(c);
      for (const c of el.children) walk(c);
    };
    walk(node);
    return n;
  };
  const count = () => {
    const roots = [...document.querySelectorAll('div[data-root-id]')];
    const imgs = [...document.images];
    return {
      roots: roots.length,
      rendered: roots.filter((r) => canvases(r) > 0).length,
      canvases: roots.map(canvases),
      images: imgs.length,
      images_decoded: imgs.filter((i) => i.complete && i.naturalWidth > 0).length,
      sections: document.querySelectorAll('section').length,
      toc_links: [...document.querySelectorAll('nav.toc a')].map((a) => a.getAttribute('href')),
    };
  };
  const t0 = Date.now();
  const poll = () => {
    const c = count();
    // BokehJS loads in the head, before the load event: without it nothing will ever draw
    const hopeless = c.roots > 0 && typeof Bokeh === 'undefined';
    if (c.rendered === c.roots || hopeless || Date.now() - t0 > %d) resolve(JSON.stringify(c));
    else setTimeout(poll, 100);
  };
  poll();
})
"""


_WRAP = """import fcntl, os, sys
a, b = (fcntl.fcntl(int(fd), fcntl.F_DUPFD, 10) for fd in sys.argv[1:3])
os.dup2(a, 3)
os.dup2(b, 4)
os.execv(sys.argv[3], sys.argv[3:])
"""


def chromium() -> str | None:
    """The Chromium executable (``chromium`` or ``chromium-browser``), or None."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        exe = shutil.which(name)
        if exe:
            return exe
    return None


class _Pipe:
    """A DevTools session over the two pipes of a Chromium process."""

    def __init__(self, exe: str, profile: str):
        to_r, self._to_w = os.pipe()
        self._from_r, from_w = os.pipe()
        cmd = [
            exe,
            "--headless",
            "--disable-gpu",
            "--no-sandbox",
            "--no-first-run",
            "--disable-extensions",
            f"--user-data-dir={profile}",
            "--remote-debugging-pipe",
            "about:blank",
        ]
        # the browser reads commands on fd 3 and writes replies on fd 4: a small Python
        # wrapper moves the pipe ends there (above 9 first, so they cannot overwrite each other)
        wrap = [sys.executable, "-c", _WRAP, str(to_r), str(from_w), *cmd]
        self.log = open(Path(profile) / "chromium.log", "w+b")
        self.proc = subprocess.Popen(wrap, pass_fds=(to_r, from_w), stdout=subprocess.DEVNULL, stderr=self.log)
        os.close(to_r)
        os.close(from_w)
        self._buf = b""
        self._id = 0
        self.events: list[dict] = []

    def _read(self, deadline: float) -> dict:
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("no reply from chromium")
            ready, _, _ = select.select([self._from_r], [], [], left)
            if ready:
                chunk = os.read(self._from_r, 1 << 20)
                if not chunk:
                    raise RuntimeError(f"chromium closed the DevTools pipe: {self.stderr()}")
                self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def call(self, method: str, params: dict | None = None, session: str | None = None, timeout=30.0) -> dict:
        """Send one command and return its result; events that arrive meanwhile are kept in :attr:`events`."""
        self._id += 1
        msg: dict = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        try:
            os.write(self._to_w, json.dumps(msg).encode() + b"\0")
        except BrokenPipeError:
            raise RuntimeError(f"chromium exited ({self.proc.poll()}): {self.stderr()}") from None
        deadline = time.monotonic() + timeout
        while True:
            r = self._read(deadline)
            if r.get("id") == self._id:
                if "error" in r:
                    raise RuntimeError(f"{method}: {r['error']}")
                return r["result"]
            self.events.append(r)

    def wait_event(self, method: str, timeout=30.0) -> dict:
        """The first event ``method`` (already received or the next to come)."""
        for e in self.events:
            if e.get("method") == method:
                return e
        deadline = time.monotonic() + timeout
        while True:
            e = self._read(deadline)
            self.events.append(e)
            if e.get("method") == method:
                return e

    def stderr(self) -> str:
        """The last lines chromium wrote to stderr."""
        self.log.flush()
        self.log.seek(0)
        return self.log.read().decode(errors="replace")[-2000:]

    def close(self):
        try:
            self.call("Browser.close", timeout=5)
        except (RuntimeError, TimeoutError, OSError):
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._to_w)
        os.close(self._from_r)
        self.log.close()


def _errors(events: list[dict]) -> list[str]:
    out = []
    for e in events:
        m, p = e.get("method"), e.get("params", {})
        if m == "Runtime.exceptionThrown":
            d = p["exceptionDetails"]
            out.append("exception: " + d.get("exception", {}).get("description", d.get("text", "")))
        elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            out.append("console.error: " + " ".join(str(a.get("value", a.get("description", ""))) for a in p["args"]))
        elif m == "Log.entryAdded" and p["entry"]["level"] == "error":
            out.append("log: " + p["entry"]["text"])
    return out


def open_reports(paths, timeout_s=20.0) -> list[dict]:
    """Load each of ``paths`` in one headless Chromium, a fresh tab each; what rendered and every error.

    Returns
    -------
    list of dict
        Per page: ``roots`` (Bokeh figure roots), ``rendered`` (roots with a drawn
        canvas), ``canvases`` (per root), ``images`` / ``images_decoded``
        (``<img>`` tags), ``sections``, ``toc_links`` (the table of contents'
        targets) and ``errors`` (console errors, uncaught exceptions, failed loads).
    """
    exe = chromium()
    if exe is None:
        raise RuntimeError("no chromium")
    out = []
    with tempfile.TemporaryDirectory(prefix="dl-chromium-") as profile:
        b = _Pipe(exe, profile)
        try:
            for path in paths:
                target = b.call("Target.createTarget", {"url": "about:blank"})["targetId"]
                s = b.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
                for domain in ("Runtime", "Log", "Page"):
                    b.call(f"{domain}.enable", session=s)
                b.events.clear()
                b.call("Page.navigate", {"url": Path(path).resolve().as_uri()}, session=s)
                b.wait_event("Page.loadEventFired", timeout=timeout_s)
                r = b.call(
                    "Runtime.evaluate",
                    {"expression": _RENDERED_JS % int(timeout_s * 1000), "awaitPromise": True, "returnByValue": True},
                    session=s,
                    timeout=timeout_s + 10,
                )
                page = json.loads(r["result"]["value"])
                b.call("Runtime.evaluate", {"expression": "0"}, session=s)  # events queued before this are in
                page["errors"] = _errors([e for e in b.events if e.get("sessionId") == s])
                out.append(page)
                b.call("Target.closeTarget", {"targetId": target})
        finally:
            b.close()
    return out
