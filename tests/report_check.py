"""Renders run reports in headless Chromium, as an operator's browser would,
and checks each page: no console errors, no request leaving the page (no
network), its plots and its cycle table present; a screenshot of each is
saved beside the report.

usage: python3 tests/report_check.py REPORT.html:MIN_PLOTS:CYCLES[:FACETS] ...

With FACETS (a bend run's), the page also draws the preform in 3-D, planned
and measured with FACETS facets each, and states their distance.
Prints one line per report; exits non-zero on the first failure.
"""
import sys

from playwright.sync_api import sync_playwright

ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]

failures = []
with sync_playwright() as p:
    browser = p.chromium.launch(executable_path="/usr/bin/chromium", headless=True, args=ARGS)
    for spec in sys.argv[1:]:
        path, min_plots, cycles, *facets = spec.split(":")
        page = browser.new_page(viewport={"width": 1200, "height": 900})
        errors, external = [], []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("request", lambda r: external.append(r.url) if not r.url.startswith(("file:", "data:", "about:")) else None)
        page.goto(f"file://{path}")
        page.wait_for_load_state("load")
        plots = page.locator("svg.plot").count()
        drawn = page.locator("svg.plot circle, svg.plot polyline, svg.plot rect").count()
        rows = max(page.locator("table.cycles tr").count() - 1, 0)
        shot = path.replace(".html", ".png")
        page.screenshot(path=shot, full_page=True)
        problems = []
        if errors:
            problems.append(f"console errors: {errors}")
        if external:
            problems.append(f"external requests: {external}")
        if plots < int(min_plots) or drawn == 0:
            problems.append(f"{plots} plots ({drawn} marks), want at least {min_plots}")
        if rows != int(cycles):
            problems.append(f"{rows} cycle rows, want {cycles}")
        if facets:
            for kind in ("planned", "measured"):
                n = page.locator(f"svg.preform3d polygon.{kind}").count()
                if n != int(facets[0]):
                    problems.append(f"{n} {kind} facets in the 3-D preform, want {facets[0]}")
            box = page.locator("svg.preform3d").bounding_box()
            if not box or box["width"] < 300:
                problems.append(f"the 3-D preform is not shown ({box})")
            said = page.locator("p.preform-distance").inner_text() if page.locator("p.preform-distance").count() else ""
            if "from the planned one" not in said:
                problems.append(f"no distance between the preforms: {said!r}")
            if page.locator("table.preform tr").count() != int(facets[0]):
                problems.append("the per-bend table lacks rows")
        print(f"{path}: {plots} plots, {rows} cycle rows, screenshot {shot}" + (f" FAILED {problems}" if problems else ""))
        failures += problems
        page.close()
    browser.close()
sys.exit(1 if failures else 0)
