"""Running the experiment through the node stack: in one process, or as processes (ddpc.py run)."""
