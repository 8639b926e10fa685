"""Screenshots of the live app in headless Chromium, to look at (run by hand, not a test).

    python -m tests.screenshots demo 5 20 60 --out /tmp/shots [--tab Guide] [--size 1100x700]

Starts the app on the scenario, opens one page, and saves a PNG at each wall-clock second given.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from app.scenario.builtins import resolve
from app.server import start
from tests.conftest import BROWSER_ARGS, CHROMIUM


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("scenario")
    p.add_argument("times", nargs="*", type=float, default=[8.0])
    p.add_argument("--out", default="/tmp/shots")
    p.add_argument("--tab", action="append", default=[])
    p.add_argument("--button", action="append", default=[], help="buttons to press first")
    p.add_argument("--crop", default="", help="x,y,w,h of the page to save as well")
    p.add_argument("--size", default="1100x700")
    p.add_argument("--resolution", type=int, default=96)
    p.add_argument("--paused", action="store_true", help="start as `virtual-surfaces --paused`")
    p.add_argument("--vehicle", choices=("disk", "robot"), help="drive it with this vehicle")
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    w, h = (int(v) for v in a.size.split("x"))
    scenario = resolve(a.scenario)
    if a.vehicle:
        scenario = scenario.with_vehicle_kind(a.vehicle)
    app = start(
        scenario,
        port=0,
        resolution=a.resolution,
        save_dir=out / "saved",
        paused=a.paused,
    )
    from playwright.sync_api import sync_playwright

    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=BROWSER_ARGS)
            page = browser.new_page(viewport={"width": w, "height": h})
            page.goto(f"http://127.0.0.1:{app.port}/")
            page.get_by_text("Connected").first.wait_for(timeout=30_000)
            t0 = time.time()
            for name in a.button:
                page.get_by_role("button", name=name).first.click()
                time.sleep(0.5)
            for tab in a.tab:
                page.get_by_role("tab", name=tab).click()
            for t in a.times:
                time.sleep(max(0.0, t - (time.time() - t0)))
                name = out / f"{a.scenario}-{t:g}s.png"
                page.screenshot(path=str(name))
                if a.crop:
                    x, y, cw, ch = (float(v) for v in a.crop.split(","))
                    crop = {"x": x, "y": y, "width": cw, "height": ch}
                    page.screenshot(path=str(name).replace(".png", "-crop.png"), clip=crop)
                print(name, f"sim t = {app.state.snapshot().t:.1f}")
            browser.close()
    finally:
        app.stop()


if __name__ == "__main__":
    main()
