"""The installed command line: `ddpc`, `python -m ddpc_experiment`, the scripts/ shim; help written once."""

import json
import subprocess
import sys
from pathlib import Path

from ddpc_controller.controller import LAWS
from ddpc_controller.qp import BACKENDS
from ddpc_experiment.cli import QP_BACKENDS, build_parser, readme

ROOT = Path(__file__).resolve().parents[2]


def test_the_readme_command_table_is_the_parsers():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert readme.rewrite(text) == text, "README's command table is stale: run `ddpc docs`"
    for command in ("run", "report", "plot", "fleet", "record", "setpoint", "excitation", "compare"):
        assert f"| `{command} " in text


def test_choices_come_from_the_backends_and_laws_themselves():
    parser = build_parser()
    assert set(QP_BACKENDS) == set(BACKENDS)
    run = parser.parse_args(["run", "--controller", LAWS[0], "--qp-backend", QP_BACKENDS[0], "--np", "7", "--nc", "3"])
    assert (run.controller, run.qp_backend, run.horizon, run.control_horizon) == (LAWS[0], QP_BACKENDS[0], 7, 3)
    assert parser.parse_args(["fleet", "--loops", "2", "--horizon", "9"]).horizon == 9  # one parent parser
    assert parser.parse_args(["compare", "--h3-max", "0.3"]).h3_max == 0.3


def test_every_way_to_start_it_is_the_same_command(in_process_e2):
    installed = Path(sys.executable).parent / "ddpc"
    for command in ([str(installed)], [sys.executable, "-m", "ddpc_experiment"],
                    [sys.executable, str(ROOT / "scripts" / "ddpc.py")]):
        result = subprocess.run([*command, "table2", "--json"], capture_output=True, text=True, timeout=300)
        assert result.returncode == 0, result.stderr
        rows = json.loads(result.stdout)
        assert rows[0]["controller"] == "minls" and f"{rows[0]['e2']:.6e}" == in_process_e2("minls", None)
        assert "usage:" in subprocess.run([*command, "--help"], capture_output=True, text=True, timeout=60).stdout
