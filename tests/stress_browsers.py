"""Many browsers, concurrent clicks, reconnects: a long check the README names (not a pytest file).

    python tests/stress_browsers.py [--browsers 10] [--seconds 60] [--placers 3] [--cycles 100]

1. ``--browsers`` headless Chromium pages stay connected for ``--seconds`` while ``--placers`` of
   them place an obstacle every second by clicking the surface. Measured: the server's frame
   interval (median, p95; at least 30 Hz means p95 ≤ 33.3 ms), that every browser ends showing the
   same obstacle count as the server, and that nothing was logged at warning level or above.
2. ``--cycles`` connect/disconnect cycles: threads and resident memory before and after.

Prints the numbers and exits 1 if a target is missed.
"""

from __future__ import annotations

import argparse
import logging
import os
import re
import resource
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.scenario.builtins import BUILTINS, DEFAULT
from app.server import start
from tests.conftest import BROWSER_ARGS, CHROMIUM, PRESS_MS


class Collect(logging.Handler):
    def __init__(self):
        super().__init__(level=logging.WARNING)
        self.records: list[str] = []

    def emit(self, record):
        self.records.append(f"{record.name}: {record.getMessage()}")


def rss_mb() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def renice_chromium(value: int) -> int:
    """Lower the priority of every Chromium process (the ones it starts later inherit it)."""
    count = 0
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            if b"chromium" in (d / "cmdline").read_bytes():
                os.setpriority(os.PRIO_PROCESS, int(d.name), value)
                count += 1
        except OSError:
            continue
    return count


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--browsers", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--placers", type=int, default=3)
    ap.add_argument("--cycles", type=int, default=100)
    ap.add_argument("--fps", type=float, default=50.0, help="the server's target frame rate")
    ap.add_argument(
        "--nice",
        type=int,
        default=0,
        help="run the browsers at this nice value (the server keeps its share of "
        "the CPU, as when the browsers are on other machines)",
    )
    args = ap.parse_args()
    if CHROMIUM is None:
        print("needs Debian's chromium (apt-get install -y chromium)")
        return 2
    from playwright.sync_api import sync_playwright

    collect = Collect()
    logging.getLogger().addHandler(collect)
    app = start(BUILTINS[DEFAULT], port=0, resolution=64, fps=args.fps, wait_for_browser=False)
    url = f"http://127.0.0.1:{app.port}/"
    ok = True
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=BROWSER_ARGS)
            if args.nice:
                print(f"browsers at nice {args.nice}: {renice_chromium(args.nice)} processes")
            pages, clients = [], []
            for i in range(args.browsers):
                # placers need a view to click into; the watchers render small (software GL)
                size = (800, 600) if i < args.placers else (320, 240)
                ctx = browser.new_context(viewport={"width": size[0], "height": size[1]})
                pg = ctx.new_page()
                t_open = time.time()
                pg.goto(url)
                pg.get_by_text("Connected").first.wait_for(timeout=300_000)
                print(f"browser {i + 1} connected in {time.time() - t_open:.1f} s", flush=True)
                pages.append(pg)
                t_wait = time.time()
                while len(app.server.get_clients()) < len(pages) and time.time() - t_wait < 60:
                    time.sleep(0.05)
                clients.append(max(app.server.get_clients()))
            n_clients = len(app.server.get_clients())
            app.viewer.frame_intervals.clear()
            t0 = time.time()
            clicks = 0
            k = 0
            # each placer looks at the middle of the surface; pick pixels left of the panel
            # whose rays hit it (the same projection as tests/test_browser.py)
            from tests.test_browser import canvas_box, pixel_ray

            g = app.state.display.grid
            cx, cy = (g.x_min + g.x_max) / 2, (g.y_min + g.y_max) / 2
            cz = float(app.state.display.on_mesh(cx, cy))
            targets = []
            for j, pg in enumerate(pages[: args.placers]):
                cam = app.server.get_clients()[clients[j]].camera
                cam.look_at = (cx, cy, cz)
                cam.position = (cx, cy - 12.0, cz + 12.0)
                time.sleep(1.0)
                box = canvas_box(pg)
                hits = []
                for u in np.linspace(0.1, 0.4, 7):
                    for w in np.linspace(0.3, 0.8, 6):
                        px, py = (
                            round(box["x"] + u * box["width"]),
                            round(box["y"] + w * box["height"]),
                        )
                        o, d = pixel_ray(
                            cam, (px - box["x"]) / box["width"], (py - box["y"]) / box["height"]
                        )
                        if app.viewer.hit_point(o, d) is not None:
                            hits.append((px, py))
                targets.append(hits)
            if any(not h for h in targets):
                print("no pixel left of the panel looks at the surface")
                return 1
            t0 = time.time()
            while time.time() - t0 < args.seconds:
                for j, pg in enumerate(pages[: args.placers]):
                    pg.mouse.click(*targets[j][(k + 3 * j) % len(targets[j])], delay=PRESS_MS)
                    clicks += 1
                k += 1
                time.sleep(max(0.0, t0 + k - time.time()))  # one click per placer per second
            intervals = app.viewer.frame_intervals.rows()[:, 0] * 1000
            time.sleep(2.0)
            server_count = len(app.state.obstacles())
            shown = []
            for pg in pages:
                pg.get_by_role("tab", name="Obstacles").click(timeout=120_000)
                text = pg.get_by_text(re.compile(r"\d+ obstacles\.")).inner_text(timeout=120_000)
                shown.append(int(text.split()[0].strip("*")))
            p50, p95 = np.percentile(intervals, [50, 95])
            print(
                f"{len(pages)} browsers ({n_clients} clients on the server) for {args.seconds:g} s, "
                f"{args.placers} placing: {clicks} clicks, server has {server_count} obstacles"
            )
            print(
                f"frame interval: median {p50:.1f} ms, p95 {p95:.1f} ms "
                f"({1000 / p95:.1f} Hz at p95); target p95 <= 33.3 ms"
            )
            print(f"obstacle counts shown by the browsers: {sorted(set(shown))}")
            ok &= p95 <= 1000 / 30 and set(shown) == {server_count}
            for pg in pages:
                pg.context.close()
            # connect/disconnect cycles
            time.sleep(1.0)
            threads0, rss0 = threading.active_count(), rss_mb()
            for _ in range(args.cycles):
                ctx = browser.new_context(viewport={"width": 320, "height": 240})
                pg = ctx.new_page()
                pg.goto(url)
                pg.get_by_text("Connected").first.wait_for(timeout=60_000)
                ctx.close()
            time.sleep(3.0)
            threads1, rss1 = threading.active_count(), rss_mb()
            print(
                f"{args.cycles} connect/disconnect cycles: threads {threads0} -> {threads1}, "
                f"resident memory {rss0:.1f} -> {rss1:.1f} MB"
            )
            ok &= threads1 <= threads0 + 2 and rss1 - rss0 < 50
            browser.close()
    finally:
        app.stop()
    warnings = [r for r in collect.records if "Server stopped" not in r]
    print(f"log records at warning or above: {len(warnings)}")
    for r in warnings[:10]:
        print("  ", r)
    ok &= not warnings
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
