"""Take ``docs/report.png``: one run of a report at one iteration, in headless Chromium.

    python docs/screenshot.py results/report.html --run 1 --iteration 4 --out docs/report.png

(``results`` from the README's first command; run 1 is the recommended settings, iteration 4 their first success.)
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from playwright.sync_api import sync_playwright


def main() -> None:
    """Open the report, set the run's iteration control, scroll to the run and save the viewport."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("report", type=Path)
    parser.add_argument("--run", type=int, default=1, help="which run of the page (0: the first)")
    parser.add_argument("--iteration", type=int, default=4)
    parser.add_argument("--out", type=Path, default=Path("docs/report.png"))
    args = parser.parse_args()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1452, "height": 1535})
        page.goto(args.report.resolve().as_uri())
        k = args.run
        page.wait_for_function(f"document.getElementById('err-{k}') && document.getElementById('err-{k}').data")
        choose = f"el => {{ el.value = {args.iteration}; el.dispatchEvent(new Event('input')); }}"
        page.eval_on_selector(f"#iter-{k}", choose)
        page.wait_for_timeout(500)
        page.eval_on_selector(f"#run-{k}", "el => el.scrollIntoView()")
        page.wait_for_timeout(300)
        page.screenshot(path=str(args.out))
        browser.close()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
