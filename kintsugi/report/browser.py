"""Open a report in headless Chromium through Playwright (for tests, screenshots and timing).

Uses the system's Chromium (Debian's ``chromium`` package), never a browser download, with a
fresh profile, and refuses every request that is not ``file:`` or ``data:``: a report must
load nothing from the network, and :attr:`Browser.blocked` lists what it tried.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run",
)
CANDIDATES = ("/usr/bin/chromium", "/usr/bin/chromium-browser")


def find_chromium() -> str | None:
    """The system Chromium binary (``KINTSUGI_CHROMIUM`` overrides), or None."""
    env = os.environ.get("KINTSUGI_CHROMIUM")
    if env:
        return env if Path(env).is_file() else None
    for c in CANDIDATES:
        if Path(c).is_file() and os.access(c, os.X_OK):
            return c
    return shutil.which("chromium")


class Browser:
    def __init__(self, context, page) -> None:
        self.context = context
        self.page = page
        self.blocked: list[str] = []
        self.console_errors: list[str] = []

    def open(self, path: str | Path, *, timeout_ms: int = 30_000) -> float:
        """Load a file and wait until its script has run; returns seconds from navigation to ready."""
        url = Path(path).resolve().as_uri()
        t0 = time.perf_counter()
        self.page.goto(url, wait_until="load", timeout=timeout_ms)
        self.page.wait_for_selector("body[data-ready='1']", state="attached", timeout=timeout_ms)
        return time.perf_counter() - t0

    def load_timing(self) -> dict:
        """The page's own navigation timing (ms from navigation start)."""
        return self.page.evaluate(
            "() => { const n = performance.getEntriesByType('navigation')[0];"
            " return {domContentLoaded: n.domContentLoadedEventEnd, load: n.loadEventEnd}; }"
        )


@contextmanager
def chromium(executable: str | None = None, *, width: int = 1280, height: int = 900) -> Iterator[Browser]:
    """A headless Chromium page with a fresh profile; every non-file request is aborted and recorded."""
    from playwright.sync_api import sync_playwright

    exe = executable or find_chromium()
    if exe is None:
        raise FileNotFoundError("no Chromium found (apt-get install chromium, or set KINTSUGI_CHROMIUM)")
    profile = tempfile.mkdtemp(prefix="kintsugi-chromium-")
    try:
        with sync_playwright() as p:
            context = p.chromium.launch_persistent_context(
                profile, executable_path=exe, headless=True, args=list(FLAGS), viewport={"width": width, "height": height},
            )
            try:
                page = context.pages[0] if context.pages else context.new_page()
                b = Browser(context, page)

                def route(r) -> None:
                    url = r.request.url
                    if url.startswith(("file:", "data:", "about:")):
                        r.continue_()
                    else:
                        b.blocked.append(url)
                        r.abort()

                context.route("**/*", route)
                page.on("console", lambda m: b.console_errors.append(m.text) if m.type == "error" else None)
                page.on("pageerror", lambda e: b.console_errors.append(str(e)))
                yield b
            finally:
                context.close()
    finally:
        shutil.rmtree(profile, ignore_errors=True)
