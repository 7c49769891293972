"""A Cyclone-runtime node that serves its parameters (runtime/parameter_services.py) until SIGINT or SIGTERM, for
the ros2cli tests: ``python -m tests.ros2.cyclone_param_node NAMESPACE [PARAMETER_CLIENTS]``. It prints
``serving <node>`` once its services exist, and logs each change and refusal."""

import sys

from ddpc_common.node_base import ContextNode
from ddpc_common.parameters import ParameterSpec
from ddpc_common.runtime.cyclone_runtime import CycloneExecutor, CycloneNodeContext, configure_logging
from ddpc_common.runtime.parameter_services import PARAMETER_CLIENTS, DictParameterStore

SPECS = [ParameterSpec("horizon", 20, "n_p, the prediction horizon", 2, 200, live=True),
         ParameterSpec("alpha", 0.5, "forgetting", 0.0, 1.0, unit="s", live=True),
         ParameterSpec("outputs", 3, "r, measured outputs", 1, 1000),
         ParameterSpec("mode", "auto", "the mode", choices=("auto", "manual", "hold"), live=True),
         ParameterSpec("flow_max", [1e-4, 1e-4], "input bounds", 0.0, None, unit="m^3/s", live=True),
         PARAMETER_CLIENTS]


def main(argv: list[str]) -> int:
    configure_logging()
    namespace = argv[0]
    values = {spec.name: spec.default for spec in SPECS}
    if len(argv) > 1:
        values[PARAMETER_CLIENTS.name] = PARAMETER_CLIENTS.coerce(argv[1])
    context = CycloneNodeContext("controller_node", namespace, values)
    context.serve_parameters(DictParameterStore(SPECS, values))
    executor = CycloneExecutor(ContextNode(context))
    print(f"serving {namespace}/controller_node", flush=True)
    executor.spin_until_interrupted()
    executor.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
