"""Prints the fault suite's summary line at the end of the run."""

from .harness import RESULTS


def pytest_terminal_summary(terminalreporter):
    if not RESULTS["faults"] and not RESULTS.get("intruders"):
        return
    terminalreporter.write_sep("=", "fault injection summary (counted from exit statuses, diagnostics and bags)")
    terminalreporter.write_line(
        f"bad inputs tried: {RESULTS['bad_tried']} messages ({RESULTS.get('expected_rejections', 0)} deliveries "
        f"to nodes), rejected: {RESULTS['bad_rejected']}, node crashes: {RESULTS['crashes']}, "
        f"samples lost in bag: {RESULTS['lost']}, faults survived: {RESULTS['survived']}/{RESULTS['faults']}, "
        f"intruders detected: {RESULTS.get('intruders_detected', 0)}/{RESULTS.get('intruders', 0)}")
    for fault, cost in RESULTS["costs"].items():
        terminalreporter.write_line(f"extra tracking error, {fault}: {cost:+.3e} m^2 (Σe²/N over the run)")
