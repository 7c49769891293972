"""Every public class, function and method of the pure blocks says what it is (python-control's
docstrings_test is the model): a docstring, and in the modules that implement the paper an equation
number in the module's docstring."""

import importlib
import inspect

import pytest

MODULES = ["ddpc_plant.three_tank", "ddpc_plant.events", "ddpc_quadruple_tank.quadruple_tank",
           "ddpc_estimator.network", "ddpc_estimator.kalman", "ddpc_estimator.realization", "ddpc_estimator.estimator",
           "ddpc_controller.minls", "ddpc_controller.predictive", "ddpc_controller.tracking_qp", "ddpc_controller.qp",
           "ddpc_controller.references", "ddpc_controller.controller", "ddpc_controller.excitation",
           "ddpc_controller.validation"]
PAPER = {"ddpc_plant.three_tank", "ddpc_estimator.network", "ddpc_estimator.kalman", "ddpc_estimator.realization",
         "ddpc_controller.minls", "ddpc_controller.predictive", "ddpc_controller.tracking_qp",
         "ddpc_controller.references"}


def _public(module):
    for name, obj in vars(module).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
            continue
        if inspect.isclass(obj) or inspect.isfunction(obj):
            yield name, obj
            if inspect.isclass(obj):
                for method, member in vars(obj).items():
                    if not method.startswith("_") and (inspect.isfunction(member) or isinstance(member, property)):
                        yield f"{name}.{method}", member


@pytest.mark.parametrize("name", MODULES)
def test_the_public_api_is_documented(name):
    module = importlib.import_module(name)
    assert module.__doc__ and module.__doc__.strip(), f"{name} has no module docstring"
    if name in PAPER:
        assert "eq" in module.__doc__, f"{name} implements the paper but cites no equation"
    undocumented = [qualified for qualified, obj in _public(module)
                    if not (inspect.getdoc(obj) or "").strip() and not isinstance(obj, property)]
    assert not undocumented, f"{name}: no docstring on {undocumented}"
