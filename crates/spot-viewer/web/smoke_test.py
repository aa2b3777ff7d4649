"""Web smoke test of the spot viewer (run by scripts/test-viewer.sh).

Loads the served viewer in headless Chromium (Debian's chromium + chromedriver
through selenium; nothing is downloaded), waits for the flag the app sets after
its first detection is drawn (``window.spotViewer.ready``), reads the number of
spots it found, compares it with the scene's truth, checks that the app did not
panic, and saves a screenshot. Exits non-zero on any failure.

    python smoke_test.py BASE_URL OUT_DIR
"""

import json
import sys
import time

from selenium import webdriver
from selenium.webdriver.chrome.service import Service

BASE = sys.argv[1].rstrip("/")
OUT = sys.argv[2]

# (name, query, expected spots, expect every truth spot matched)
CASES = [
    ("web-frame", "scenario=paper1-discs&method=adaptive", 9, True),
    ("web-zoom", "scenario=paper1-discs&method=adaptive&spot=4&zoom=40", 9, True),
    ("web-fpga", "scenario=paper2-small&method=fpga", 12, True),
    ("web-led", "scenario=led-target&frames=1&method=adaptive&bench=40", 12, True),
]


def driver():
    opts = webdriver.ChromeOptions()
    opts.binary_location = "/usr/bin/chromium"
    for a in [
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--window-size=1280,800",
    ]:
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)


def wait_for(d, cond_js, timeout):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if d.execute_script("return window.spotPanicked === true"):
            return "panicked"
        if d.execute_script(cond_js):
            return "ok"
        time.sleep(0.25)
    return "timeout"


def main():
    failures = []
    results = {}
    d = driver()
    try:
        for name, query, want, all_matched in CASES:
            url = f"{BASE}/?fresh&{query}"
            t0 = time.time()
            d.get(url)
            bench = "bench=" in query
            # The bench case reports once more after its timed frames.
            cond = "const s = window.spotViewer; return s && s.ready === true && s.draws >= %d" % (2 if bench else 1)
            state = wait_for(d, cond, 240 if bench else 120)
            status = d.execute_script("const e = document.getElementById('spot-status'); return e ? e.textContent : ''")
            s = d.execute_script("return window.spotViewer") or {}
            # Let the frame that set the flag reach the screen before the screenshot.
            time.sleep(1.0)
            shot = f"{OUT}/{name}.png"
            d.save_screenshot(shot)
            logs = [e["message"] for e in d.get_log("browser")]
            results[name] = {"state": state, "seconds": round(time.time() - t0, 1), "viewer": s, "status": status, "screenshot": shot}
            print(f"{name}: {state} in {time.time() - t0:.1f} s: {status}")
            if state != "ok":
                failures.append(f"{name}: {state}; status `{status}`; console: {logs[-5:]}")
                continue
            if s.get("error"):
                failures.append(f"{name}: the method failed: {s['error']}")
            if s.get("spots") != want:
                failures.append(f"{name}: {s.get('spots')} spots found, want {want}")
            if s.get("truth") != want:
                failures.append(f"{name}: truth has {s.get('truth')} spots, want {want}")
            if all_matched and s.get("matched") != want:
                failures.append(f"{name}: {s.get('matched')} of {want} truth spots matched")
            panics = [m for m in logs if "panicked" in m]
            if panics:
                failures.append(f"{name}: panic in the console: {panics[0]}")
    finally:
        d.quit()
    with open(f"{OUT}/web-results.json", "w") as f:
        json.dump(results, f, indent=2)
    if failures:
        print("WEB SMOKE TEST FAILED:\n  " + "\n  ".join(failures))
        sys.exit(1)
    print("web smoke test passed")


if __name__ == "__main__":
    main()
