"""Which middleware runs the nodes and tools: rclpy where it imports, Cyclone DDS otherwise.

``DDPC_RUNTIME=rclpy`` or ``DDPC_RUNTIME=cyclonedds`` picks one explicitly (on a
machine with both). Everything here imports its runtime lazily, so choosing
rclpy never imports cyclonedds and the other way round.
"""

from __future__ import annotations

import importlib
import os

from ..errors import RuntimeChoiceError

RUNTIMES = ("rclpy", "cyclonedds")
_MODULES = {"rclpy": ".rclpy_runtime", "cyclonedds": ".cyclone_runtime"}


def runtime_name(environ=None) -> str:
    """The runtime to use: DDPC_RUNTIME if set, else rclpy if it imports, else cyclonedds."""
    environ = os.environ if environ is None else environ
    choice = environ.get("DDPC_RUNTIME", "").strip().lower()
    if choice and choice not in RUNTIMES:
        raise RuntimeChoiceError(f"DDPC_RUNTIME={choice!r} is invalid: valid values are {list(RUNTIMES)} or unset")
    if choice:
        return choice
    try:
        import rclpy  # noqa: F401
    except ImportError:
        return "cyclonedds"
    return "rclpy"


def module(name: str | None = None):
    """The runtime module (``node_context``, ``executor``, ``build_node``, ``configure_logging``, ``NAME``)."""
    name = name or runtime_name()
    try:
        return importlib.import_module(_MODULES[name], __package__)
    except ImportError as error:
        raise RuntimeChoiceError(f"the {name} runtime does not import here ({error}); "
                                 f"set DDPC_RUNTIME to one of {list(RUNTIMES)} that is installed") from None


def node_context(name: str, namespace: str = "", specs=(), overrides: dict | None = None):
    """A node context on the current runtime, parameters from ``specs`` with ``overrides``."""
    return module().node_context(name, namespace, specs, overrides)


def executor(*nodes):
    """An executor of the current runtime for ``nodes`` (objects with a ``context``)."""
    return module().executor(*nodes)
