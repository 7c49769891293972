"""A ParameterClient (runtime/parameter_services.py) on the Cyclone runtime calling a node's parameter services,
for the tests on a real ROS 2: ``python -m tests.ros2.cyclone_param_client NODE``. It prints one JSON object:
what list, get, set (each on its own), set atomically, get again, types and describe answered."""

import json
import sys

from ddpc_common.runtime.cyclone_runtime import CycloneNodeContext
from ddpc_common.runtime.parameter_services import ParameterClient


def main(argv: list[str]) -> int:
    tool = CycloneNodeContext("ddpc_param_probe", "/", {})
    client = ParameterClient(tool, argv[0], timeout=20.0)
    names = ["horizon", "alpha", "weights", "topic"]
    answers = {"list": client.list(), "get": client.get(names)}
    answers["set"] = client.set({"horizon": 40, "alpha": 1, "topic": "other", "horizon_too_far": 1})
    answers["out_of_range"] = client.set({"horizon": 500})
    answers["atomic"] = client.set_atomically({"horizon": 41, "weights": [3, 4]})
    answers["after"] = client.get(names)
    answers["types"] = client.types(names)
    answers["describe"] = {name: {"read_only": d.read_only, "integer_range": [
        (r.from_value, r.to_value, r.step) for r in d.integer_range], "description": d.description}
        for name, d in client.describe(["horizon", "topic"]).items()}
    client.close()
    tool.close()
    print(json.dumps(answers))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
