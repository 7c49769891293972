"""What the nodes of a run report about intruders and conflicts (``ddpc.py run`` and ``report``).

Every node's diagnostics end with running counts of refused messages by kind
(contract.REJECT_FIELDS); the last diagnostics message of each node therefore
says what it saw over the whole run. A store that kept a second, different
message for a sample (a bag read back, where writers cannot be told apart)
adds its own conflicts.
"""

from __future__ import annotations

from ddpc_common import contract

GUARD = {"rejected_intruder": "message(s) from unexpected writers refused",
         "rejected_causality": "message(s) written before the levels of their sample refused",
         "rejected_conflict": "conflict(s): two different messages for one sample (safe action taken)",
         "unexpected_writers": "unexpected writer(s) discovered"}
INCIDENTS = ("rejected_intruder", "rejected_conflict", "unexpected_writers")  # these fail a run


def _fields(topic: str, outputs: int, inputs: int) -> tuple[str, ...]:
    return {"plant/diagnostics": contract.plant_fields(outputs, inputs),
            "estimator/diagnostics": contract.estimator_fields(outputs),
            "controller/diagnostics": contract.CONTROLLER_FIELDS}[topic]


def guard_report(store, outputs: int, inputs: int, foreign: dict | None = None) -> tuple[list[str], bool]:
    """(lines describing every guard count that is not zero, True if any of them fails the run)."""
    lines, failed = [], False
    for topic, node in (("plant/diagnostics", "plant"), ("estimator/diagnostics", "estimator"),
                        ("controller/diagnostics", "controller")):
        message = store.last.get(topic)
        if message is None:
            continue
        values = dict(zip(_fields(topic, outputs, inputs), message.values))
        for field, text in GUARD.items():
            count = int(values.get(field, 0))
            if count:
                lines.append(f"{node}: {count} {text}")
                failed = failed or field in INCIDENTS
    for topic, samples in sorted(store.conflicts.items()):
        lines.append(f"{topic}: {len(samples)} sample(s) came twice with different values (from sample "
                     f"{min(samples)}): two writers")
        failed = True
    for topic, count in sorted((foreign or {}).items()):
        lines.append(f"recorder: {count} {topic} message(s) from writers other than the topic's node (in the bag, "
                     "not in the metrics)")
        failed = True
    return lines, failed
