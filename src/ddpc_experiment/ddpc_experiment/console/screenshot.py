"""The faceplate's screenshot in docs/figures/console.png, taken in Debian's headless chromium during the worked
example of docs/operations.md, and what it shows, kept in the PNG (a text chunk ``ddpc-console``) so a test can
tell it is current: the page's sections, the trend's series, the settings the nodes declare live and the
audit trail of the example's operations. Pixels differ between machines; these do not.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
# no call beyond this machine: without the background-networking flags chromium tries to reach its vendor
CHROMIUM_ARGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync")
KEY = "ddpc-console"
EXAMPLE = "/example"  # the worked example's namespace
EXAMPLE_RATE = 10.0  # realtime speed-up: the 1605 s example in 160 s
AFTER = 1010.0  # s of the example's clock: past its last operation (the retune at 1000 s) and that sample
VIEWPORT = {"width": 1400, "height": 1500}

FACTS_JS = """() => {
  const text = (el) => el.innerText.trim();
  const plots = Array.from(document.querySelectorAll('.js-plotly-plot'));
  return {
    sections: Array.from(document.querySelectorAll('.text-h6, .q-card .text-bold')).map(text),
    series: plots.map(p => (p.data || []).map(t => t.name)),
    live_settings: Array.from(document.querySelectorAll('[data-testid^="set-"]'))
        .map(el => el.getAttribute('data-testid').slice(4)).sort(),
    audit: Array.from(document.querySelectorAll('[data-testid="audit"] tbody tr'))
        .map(tr => Array.from(tr.querySelectorAll('td')).map(text)),
  };
}"""


def launch(playwright):
    """Debian's chromium, headless (Playwright's own browsers are never downloaded); Playwright starts it on an
    empty profile of its own (``--user-data-dir`` in a new temporary directory)."""
    return playwright.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS))


def page_facts(page) -> dict:
    """What the faceplate shows that does not depend on the machine or the moment: see the module."""
    facts = page.evaluate(FACTS_JS)
    facts["series"] = [sorted(set(names)) for names in facts["series"]]
    return facts


def example_facts_ready(facts: dict) -> bool:
    """The example's four operations in the audit trail, each placed at its sample."""
    rows = facts["audit"]
    return len(rows) >= 4 and all(row and row[0].isdigit() for row in rows)


def read_facts(path: Path) -> dict:
    from PIL import Image

    return json.loads(Image.open(path).text[KEY])


def write_png(screenshot: bytes, facts: dict, path: Path) -> None:
    import io

    from PIL import Image
    from PIL.PngImagePlugin import PngInfo

    info = PngInfo()
    info.add_text(KEY, json.dumps(facts, sort_keys=True))
    Image.open(io.BytesIO(screenshot)).save(path, pnginfo=info, optimize=True)


def start_example(root: Path, out: Path, port: int) -> dict[str, subprocess.Popen]:
    """The worked example (scenarios/operations.yaml, realtime) in EXAMPLE and a console on ``port``."""
    from ddpc_experiment.stack import processes

    ddpc = [sys.executable, "-m", "ddpc_experiment"]
    commands = {"example": [*ddpc, "run", "--config", str(root / "scenarios" / "operations.yaml"), "--mode",
                            "realtime", "--rate", str(EXAMPLE_RATE), "--namespace", EXAMPLE, "--bag",
                            str(out / "example")],
                "console": [*ddpc, "console", "--port", str(port)]}
    return processes.start_logged(commands, out)


def wait_for_page(url: str, timeout: float = 60.0) -> None:
    import urllib.request

    deadline = time.monotonic() + timeout
    while True:
        try:
            with urllib.request.urlopen(url, timeout=2.0):
                return
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)


def wait_until(page, facts_ok, timeout: float) -> dict:
    deadline = time.monotonic() + timeout
    while True:
        facts = page_facts(page)
        if facts_ok(facts) or time.monotonic() > deadline:
            return facts
        time.sleep(1.0)


def faceplate_at(page, after: float, timeout: float) -> dict:
    """Wait until the faceplate's trend reaches ``after`` s and the audit trail is complete; its facts."""
    page.wait_for_function("""(after) => { const p = document.querySelector('.js-plotly-plot');
        return p && p.data && p.data.some(t => t.x.length && t.x[t.x.length - 1] >= after); }""", arg=after,
                           timeout=1e3 * timeout)
    return wait_until(page, example_facts_ready, 30.0)


def take(root: Path, path: Path, port: int = 8765) -> dict:
    """Run the worked example with a console, screenshot its faceplate after the last operation; the facts."""
    from playwright.sync_api import sync_playwright

    from ddpc_experiment.stack import processes

    out = Path(tempfile.mkdtemp(prefix="ddpc-screenshot-"))
    started = start_example(root, out, port)
    try:
        wait_for_page(f"http://127.0.0.1:{port}/")
        with sync_playwright() as playwright:
            browser = launch(playwright)
            try:
                page = browser.new_page(viewport=VIEWPORT)
                page.goto(f"http://127.0.0.1:{port}/loop?ns={EXAMPLE}")
                facts = faceplate_at(page, AFTER, 600.0)
                write_png(page.screenshot(full_page=True), facts, path)
            finally:
                browser.close()
    finally:
        processes.stop(started)
        if os.environ.get("DDPC_KEEP") is None:
            shutil.rmtree(out, ignore_errors=True)
    return facts
