"""The browser dialogues' first view with a warm cache, in Debian's chromium: one JSON object per line.

    python -m benchmarks.pages

For each page, from the navigation's start to the first view visible (the matrix's coloured
fields, the 3D view's full image, the map's image), after one load that warmed the service's
cache and the browser's; the median of 7 loads, each in a fresh tab (the browser's HTTP cache
kept, as for a returning user). The peer: the same browser loading a bare static page of the
service (/static/siat.css), which no page can beat. Budget (issue 13): 1000 ms.
"""

from __future__ import annotations

import json
import statistics
import tempfile

from benchmarks.service import start_server

RUNS = 7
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
READY = {
    "/": "() => [...document.querySelectorAll('td.cell')].some(c => c.style.background)",
    "/scene": "() => { const i = document.getElementById('view-img'); "
    "return i.complete && i.naturalWidth >= 512; }",
    "/map": "() => { const i = document.getElementById('map-img'); "
    "return i.dataset.src && i.complete && i.naturalWidth > 0; }",
    "/static/siat.css": "() => document.readyState === 'complete'",
}


def first_view_ms(context, url: str, ready: str) -> float:
    page = context.new_page()
    try:
        page.goto(url, wait_until="commit")
        page.wait_for_function(ready, timeout=60_000, polling="raf")
        return page.evaluate("() => performance.now()")
    finally:
        page.close()


def main() -> None:
    from playwright.sync_api import sync_playwright

    tmp = tempfile.mkdtemp(prefix="siat-bench-pages-")
    proc, url, _ = start_server(f"{tmp}/cache")
    try:
        with sync_playwright() as pw:
            context = pw.chromium.launch_persistent_context(
                f"{tmp}/profile",
                executable_path="/usr/bin/chromium",
                headless=True,
                args=FLAGS,
                viewport={"width": 1280, "height": 800},
            )
            results = {}
            for path, ready in READY.items():
                first_view_ms(context, url + path, ready)  # warms the service and the browser
                results[path] = [first_view_ms(context, url + path, ready) for _ in range(RUNS)]
            context.close()
        peer = statistics.median(results.pop("/static/siat.css"))
        for path, samples in results.items():
            median = statistics.median(samples)
            print(
                json.dumps(
                    {
                        "name": f"first_view {path}",
                        "median_ms": round(median, 1),
                        "runs": RUNS,
                        "min_ms": round(min(samples), 1),
                        "max_ms": round(max(samples), 1),
                        "peer": "static asset load",
                        "peer_ms": round(peer, 1),
                        "ratio_to_peer": round(median / peer, 2),
                        "budget_ms": 1000.0,
                    }
                ),
                flush=True,
            )
    finally:
        proc.terminate()
        proc.wait()


if __name__ == "__main__":
    main()
