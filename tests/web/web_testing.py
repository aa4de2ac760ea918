"""Debian's Chromium, driven by Playwright's Python package (which never downloads a browser
here: it is pointed at /usr/bin/chromium), and a page wrapper that records what a test checks:
console errors, uncaught exceptions and every request the page makes."""

from __future__ import annotations

import importlib.util
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlsplit

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = os.environ.get("SIAT_CHROMIUM", "/usr/bin/chromium")
#: Screenshots, kept as test artefacts (CI can archive the folder).
ARTEFACTS = Path(os.environ.get("SIAT_TEST_ARTEFACTS", ROOT / "artefacts")) / "web"
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
DESKTOP = {"width": 1280, "height": 800}
PHONE = {"width": 390, "height": 844}


def load_server_class():
    """tests/service/servers.py's Server (a real uvicorn process), imported by path."""
    spec = importlib.util.spec_from_file_location(
        "siat_test_servers", ROOT / "tests" / "service" / "servers.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.Server


def chromium_available() -> bool:
    return Path(CHROMIUM).exists() or shutil.which(CHROMIUM) is not None


class Browser:
    """One Chromium for the session, with an empty profile directory (--user-data-dir)."""

    def __init__(self):
        from playwright.sync_api import sync_playwright

        self.profile = tempfile.mkdtemp(prefix="siat-chromium-")
        self._pw = sync_playwright().start()
        self.context = self._pw.chromium.launch_persistent_context(
            self.profile,
            executable_path=CHROMIUM,
            headless=True,
            args=FLAGS,
            viewport=DESKTOP,
            service_workers="block",
        )

    def close(self):
        self.context.close()
        self._pw.stop()
        shutil.rmtree(self.profile, ignore_errors=True)


@dataclass
class Watched:
    """A page, and what it did."""

    page: object
    origin: str
    console_errors: list[str] = field(default_factory=list)
    page_errors: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)

    def outside(self) -> list[str]:
        """Requests that left the service (anything but its origin and data: URLs)."""
        base = urlsplit(self.origin)
        return [
            u
            for u in self.requests
            if not u.startswith("data:")
            and (urlsplit(u).scheme, urlsplit(u).netloc) != (base.scheme, base.netloc)
        ]

    def views(self) -> list[str]:
        return [u for u in self.requests if "/views/" in u]

    def clean(self) -> None:
        assert not self.page_errors, self.page_errors
        assert not self.console_errors, self.console_errors
        assert not self.outside(), self.outside()

    def shot(self, name: str) -> Path:
        ARTEFACTS.mkdir(parents=True, exist_ok=True)
        path = ARTEFACTS / f"{name}.png"
        self.page.screenshot(path=str(path))
        return path


def watch(context, origin: str, viewport: dict | None = None) -> Watched:
    page = context.new_page()
    if viewport:
        page.set_viewport_size(viewport)
    w = Watched(page, origin)
    page.on("console", lambda m: w.console_errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: w.page_errors.append(str(e)))
    page.on("request", lambda r: w.requests.append(r.url))
    page.on("requestfailed", lambda r: w.failed.append(f"{r.url}: {r.failure}"))
    return w
