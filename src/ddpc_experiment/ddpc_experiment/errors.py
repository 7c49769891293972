"""The exceptions of ddpc_experiment: each names what was wrong and what is valid."""


class ScenarioError(ValueError):
    """A scenario setting is invalid."""


class RunError(RuntimeError):
    """The run failed: a node died, or the scenario did not finish in time."""
