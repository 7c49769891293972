"""``python -m ddpc_experiment``: the ddpc command line (ddpc_experiment/cli)."""

import sys

from ddpc_experiment.cli import main

sys.exit(main())
