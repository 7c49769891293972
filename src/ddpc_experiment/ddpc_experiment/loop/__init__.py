"""The experiment as data and its in-process closed loop: scenario, scenario files, metrics."""
