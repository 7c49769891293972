"""The console in a real browser: Debian's headless chromium driven by Playwright, beside loops on rclpy, in a
network namespace with only loopback (part of ``make test``, which installs Debian's chromium).

Three things run at once for the whole module: the worked example of docs/operations.md (``/example``,
scenarios/operations.yaml, untouched: its faceplate is the one in docs/figures/console.png), the paper's loop
in a namespace of the module's own (the one the tests command; like every test's loop, it meets no other test's
nodes), and a small ``ddpc fleet``; one console sees them all.
"""

import os
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from playwright import sync_api as playwright_api

from ddpc_experiment.console import screenshot
from ddpc_experiment.stack import processes

ROOT = Path(__file__).resolve().parents[2]
PORT = 18000 + os.getpid() % 1000
FLEET_LOOPS = 3
PAPER = f"/console_paper{os.getpid()}"  # the commanded loop's namespace
CONTROLLER = f"{PAPER}/controller_node"


def ddpc(*args) -> list[str]:
    return [sys.executable, "-m", "ddpc_experiment", *args]


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    """The example, the paper's loop, a fleet and the console, running; their logs' directory."""
    if not Path(screenshot.CHROMIUM).exists():
        pytest.fail(f"no {screenshot.CHROMIUM}: `make test` installs Debian's chromium (apt-get install chromium)")
    out = tmp_path_factory.mktemp("console")
    commands = {
        "example": ddpc("run", "--config", str(ROOT / "scenarios" / "operations.yaml"), "--mode", "realtime",
                        "--rate", str(screenshot.EXAMPLE_RATE), "--namespace", screenshot.EXAMPLE,
                        "--bag", str(out / "example")),
        "paper": ddpc("run", "--mode", "realtime", "--rate", "10", "--namespace", PAPER, "--bag", str(out / "paper")),
        "fleet": ddpc("fleet", "--loops", str(FLEET_LOOPS), "--rate", "10", "--duration", "400", "--record", "0",
                      "--out", str(out / "fleet")),
        "console": ddpc("console", "--port", str(PORT)),
    }
    started = processes.start_logged(commands, out)
    try:
        screenshot.wait_for_page(f"http://127.0.0.1:{PORT}/")
        yield out
    finally:
        processes.stop(started)


@pytest.fixture(scope="module")
def browser(system):
    with playwright_api.sync_playwright() as playwright:
        chromium = screenshot.launch(playwright)
        yield chromium
        chromium.close()


@pytest.fixture
def faceplate(browser):
    page = browser.new_page(viewport=screenshot.VIEWPORT)
    outside = []
    page.on("request", lambda request: outside.append(request.url)
            if not request.url.startswith(f"http://127.0.0.1:{PORT}/") else None)
    page.goto(f"http://127.0.0.1:{PORT}/loop?ns={PAPER}")
    yield page
    page.close()
    assert outside == [], "the page asked for something beyond the console"


def points(page, panel: str) -> dict:
    """{series: [(t, value)]} as the browser's plot holds them (what Plotly drew)."""
    return page.evaluate("""(panel) => { const p = document.querySelector(`[data-panel="${panel}"] .js-plotly-plot`)
        || Array.from(document.querySelectorAll('.js-plotly-plot'))[panel === 'outputs' ? 0 : 1];
        const out = {}; for (const t of (p.data || [])) out[t.name] = t.x.map((x, i) => [x, t.y[i]]); return out; }""",
                         panel)


def wait_for(what, timeout: float = 60.0, every: float = 0.5):
    deadline = time.monotonic() + timeout
    while True:
        value = what()
        if value or time.monotonic() > deadline:
            return value
        time.sleep(every)


@pytest.fixture(scope="module")
def reader(system):
    """An rclpy node of the test's own, to read parameters back as ``ros2 param get`` does."""
    from rclpy.node import Node

    from ddpc_common.ros import init

    init()
    node = Node("console_test_reader")
    yield node
    node.destroy_node()


def param_get(reader, node: str, name: str):
    import rclpy
    from rcl_interfaces.srv import GetParameters

    from ddpc_experiment.console.ros import parameter_value

    client = reader.create_client(GetParameters, f"{node}/get_parameters")
    try:
        assert client.wait_for_service(timeout_sec=30.0), f"{node}/get_parameters not offered"
        future = client.call_async(GetParameters.Request(names=[name]))
        rclpy.spin_until_future_complete(reader, future, timeout_sec=30.0)
        return parameter_value(future.result().values[0])
    finally:
        reader.destroy_client(client)


def test_the_trend_has_points_after_a_few_samples(faceplate):
    drawn = wait_for(lambda: len(points(faceplate, "outputs").get("tank 1", [])) >= 5)
    assert drawn, f"no trend: {points(faceplate, 'outputs')}"
    outputs = points(faceplate, "outputs")
    assert {"tank 1", "tank 2", "tank 3", "reference 1", "reference 2"} <= set(outputs)
    expected = {"pump 1", "pump 2", "flow_max 1", "flow_min 2"}  # the bounds, once the controller's are read
    assert wait_for(lambda: expected <= set(points(faceplate, "inputs"))), points(faceplate, "inputs").keys()


def test_manual_puts_the_controller_in_manual_and_the_flows_hold(faceplate, reader):
    faceplate.get_by_test_id("mode-manual").click(timeout=60_000)
    faceplate.get_by_test_id("manual-answer").get_by_text("accepted").wait_for(timeout=30_000)
    assert param_get(reader, CONTROLLER, "control_mode") == "manual"
    mode = faceplate.get_by_test_id("mode")
    assert wait_for(lambda: mode.inner_text() == "manual", 30.0), mode.inner_text()
    settled = points(faceplate, "inputs")["pump 1"][-1][0]  # in force from the next sample: count after this one
    assert wait_for(lambda: len([p for p in points(faceplate, "inputs")["pump 1"] if p[0] > settled]) >= 4)
    held = [p for p in points(faceplate, "inputs")["pump 1"] if p[0] > settled]
    assert len({value for _, value in held}) == 1, f"the flows moved in manual: {held}"
    faceplate.get_by_test_id("mode-auto").click()
    faceplate.get_by_test_id("manual-answer").get_by_text("control_mode = auto: accepted").wait_for(timeout=30_000)


def test_a_new_setpoint_reaches_the_reference(faceplate):
    faceplate.get_by_test_id("setpoint-1").fill("0.25", timeout=60_000)
    faceplate.get_by_test_id("setpoint-2").fill("0.18")
    faceplate.get_by_test_id("setpoint-send").click()
    faceplate.get_by_test_id("setpoint-answer").get_by_text("in force from sample").wait_for(timeout=30_000)
    assert wait_for(lambda: points(faceplate, "outputs")["reference 1"][-1][1] == 0.25), \
        points(faceplate, "outputs")["reference 1"][-3:]
    assert points(faceplate, "outputs")["reference 2"][-1][1] == 0.18


def test_a_20_m_setpoint_shows_the_nodes_refusal(faceplate):
    faceplate.get_by_test_id("setpoint-1").fill("20", timeout=60_000)
    faceplate.get_by_test_id("setpoint-2").fill("0.2")
    faceplate.get_by_test_id("setpoint-send").click()
    answer = faceplate.get_by_test_id("setpoint-answer")
    answer.get_by_text(f"refused by {CONTROLLER}").wait_for(timeout=30_000)
    assert "outside" in answer.inner_text()  # the controller's own words: the range it holds setpoints to
    time.sleep(2.0)
    assert 20.0 not in [value for _, value in points(faceplate, "outputs")["reference 1"]]


def test_a_refused_setting_shows_the_reason_and_changes_nothing(faceplate, reader):
    entry = faceplate.get_by_test_id(f"set-{CONTROLLER}-horizon")
    entry.fill("1", timeout=60_000)
    faceplate.get_by_test_id(f"send-{CONTROLLER}-horizon").click()
    answer = faceplate.get_by_test_id(f"answer-{CONTROLLER}-horizon")
    answer.get_by_text(f"refused by {CONTROLLER}").wait_for(timeout=30_000)
    assert param_get(reader, CONTROLLER, "horizon") == 20


def test_a_retune_of_the_horizon_appears_in_the_audit_trail(faceplate, reader):
    faceplate.get_by_test_id(f"set-{CONTROLLER}-horizon").fill("40", timeout=60_000)
    faceplate.get_by_test_id(f"send-{CONTROLLER}-horizon").click()
    faceplate.get_by_test_id(f"answer-{CONTROLLER}-horizon").get_by_text("accepted").wait_for(timeout=30_000)
    row = faceplate.get_by_test_id("audit").locator("tr", has_text="horizon: 20 → 40")
    row.wait_for(timeout=30_000)
    assert wait_for(lambda: row.locator("td").first.inner_text().isdigit(), 30.0), row.inner_text()  # its sample
    assert "/ddpc_console" in row.inner_text()  # who: the console's node name
    assert param_get(reader, CONTROLLER, "horizon") == 40


def test_the_fleet_table_lists_every_loop(browser):
    page = browser.new_page(viewport=screenshot.VIEWPORT)
    page.goto(f"http://127.0.0.1:{PORT}/")
    expected = [PAPER, screenshot.EXAMPLE, *[f"loop{i:04d}" for i in range(FLEET_LOOPS)]]
    grid = page.get_by_test_id("fleet")
    assert wait_for(lambda: all(grid.get_by_text(name, exact=False).count() for name in expected), 120.0), \
        grid.inner_text()
    page.get_by_test_id("filter").fill("loop0001")
    assert wait_for(lambda: grid.locator(".ag-row").count() == 1, 10.0), grid.inner_text()
    grid.locator(".ag-row").first.click()
    page.wait_for_url("**/loop?ns=*loop0001", timeout=10_000)
    page.close()


def test_the_screenshot_in_the_docs_is_current(browser):
    """docs/figures/console.png shows the example's faceplate as this console draws it: regenerate with `make
    screenshot` when this fails for a change of the page."""
    page = browser.new_page(viewport=screenshot.VIEWPORT)
    page.goto(f"http://127.0.0.1:{PORT}/loop?ns={screenshot.EXAMPLE}")
    facts = screenshot.faceplate_at(page, screenshot.AFTER, 300.0)
    page.close()
    assert facts == screenshot.read_facts(ROOT / "docs" / "figures" / "console.png"), \
        "docs/figures/console.png is stale: run `make screenshot`"


def test_an_address_beyond_loopback_needs_a_token_which_every_request_brings(system):
    refused = subprocess.run(ddpc("console", "--host", "0.0.0.0"), capture_output=True, text=True, timeout=60)
    assert refused.returncode == 2 and "give a token" in refused.stderr
    port = PORT + 1
    gated = processes.start_logged({"gated": ddpc("console", "--port", str(port), "--token", "s3cret", "--read-only",
                                                  "--name", "ddpc_console_gated")}, system)
    try:
        screenshot.wait_for_page(f"http://127.0.0.1:{port}/?token=s3cret")
        with pytest.raises(urllib.error.HTTPError) as error:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/loop?ns=/", timeout=10)
        assert error.value.code == 401
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/loop?ns=/&token=s3cret", timeout=10) as answer:
            assert answer.status == 200 and "ddpc_console_token=s3cret" in answer.headers["set-cookie"]
    finally:
        processes.stop(gated)
