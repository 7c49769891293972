"""Controllers to compare the paper's method with (``ddpc.py compare``); none is part of the node stack."""
