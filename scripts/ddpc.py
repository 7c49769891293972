#!/usr/bin/env python3
"""ddpc command line (the installed `ddpc`, `python -m ddpc_experiment`): see ddpc_experiment/cli."""
import sys

from ddpc_experiment.cli import main

if __name__ == "__main__":
    sys.exit(main(prog="ddpc.py"))
