"""A node's parameters while it runs (issue 17): what ``ros2 param set``, ``ddpc param set`` and a scenario's
``operations`` change. No middleware: a node serves its :class:`LiveParameters` through rclpy's parameter
services (node_base.DdpcNode: the set-parameters callback); the tests call it directly.

A change is validated as a whole: every name declared and ``live`` (ParameterSpec.live, declared where the
setting is), every value through its spec, then the node's own check of the result (an inconsistent change is
refused with the reason, and nothing of it is applied). :class:`LiveParameters` queues an accepted change for
the node to apply at its next sample, and logs who changed what, old -> new.
"""

from __future__ import annotations

import logging
from typing import Callable

from .errors import ParameterError
from .parameters import ParameterSpec, declared

LOG = logging.getLogger("ddpc.parameters")


def validate_change(specs: dict[str, ParameterSpec], changes: dict[str, object]) -> dict[str, object]:
    """The coerced values of ``changes``; raise :class:`ParameterError` at the first one that is not declared,
    not live (read-only while the node runs), or invalid for its spec."""
    coerced = {}
    for name, value in changes.items():
        spec = specs.get(name)
        if spec is None:
            raise ParameterError(f"parameter '{name}' is not declared: valid names are {sorted(specs)}")
        if not spec.live:
            live = sorted(n for n, s in specs.items() if s.live)
            raise ParameterError(f"parameter '{name}' is read-only while the node runs: "
                                 f"{'the live ones are ' + str(live) if live else 'none is live'}")
        coerced[name] = spec.coerce(value)
    return coerced


class LiveParameters:
    """A ddpc node's live parameters: ``values`` is the node's parameter dict (updated when a change
    is accepted), ``check(pending)`` the node's consistency check of every change not yet applied, merged
    (raise ParameterError, or the node's own error types listed in ``errors``, with the reason), and
    :meth:`take` hands the node what to apply at its next sample, with who asked."""

    def __init__(self, items, values: dict, check: Callable[[dict], None], logger=LOG,
                 errors: tuple[type[Exception], ...] = ()):
        self.specs = {spec.name: spec for spec in declared(list(items), dict(values))}
        self.values = values
        self._check = check
        self._errors = (ParameterError, *errors)
        self.logger = logger
        self.pending: list[tuple[dict, str, dict]] = []  # (changes, caller, old values), in arrival order
        self.refused = 0

    def merged(self) -> dict:
        """Every change accepted and not yet applied, the later ones over the earlier."""
        merged: dict = {}
        for changes, _, _ in self.pending:
            merged.update(changes)
        return merged

    def set_parameters(self, changes: dict, caller: str) -> tuple[bool, str]:
        try:
            coerced = validate_change(self.specs, changes)
            self._check({**self.merged(), **coerced})
        except self._errors as error:
            self.refused += 1
            self.logger.warning(f"refused a parameter change by {caller}: {error}")
            return False, str(error)
        old = {name: self.values.get(name) for name in coerced}
        self.values.update(coerced)
        self.pending.append((coerced, caller, old))
        return True, ""

    def take(self) -> list[tuple[dict, str, dict]]:
        """The accepted changes to apply now (changes, caller, old values), oldest first; the queue empties."""
        pending, self.pending = self.pending, []
        return pending


def describe_change(changes: dict, old: dict) -> str:
    """``horizon 20 -> 40, mode 'auto' -> 'manual'``: what an audit line says."""
    return ", ".join(f"{name} {old.get(name)!r} -> {value!r}" for name, value in changes.items())
