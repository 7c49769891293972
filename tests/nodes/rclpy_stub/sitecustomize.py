"""A ROS 2 machine without PyPI cyclonedds, as far as imports go (tests/nodes/test_rclpy_imports.py).

On this interpreter's path first: ``cyclonedds`` cannot be imported, and the
rclpy, rcl_interfaces and std_msgs modules the rclpy runtime imports exist as
stubs whose attributes are plain classes taking keyword arguments.
"""

import importlib.abc
import sys
import types


class _Blocked(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "cyclonedds" or name.startswith("cyclonedds."):
            raise ImportError(f"No module named {name!r} (blocked: a ROS 2 machine without PyPI cyclonedds)")
        return None


class _Stub:
    def __init__(self, *args, **kwargs):
        self.args = args
        self.__dict__.update(kwargs)


class _StubModule(types.ModuleType):
    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        value = type(name, (Exception if name.endswith("Exception") else _Stub,), {})
        setattr(self, name, value)
        return value


sys.meta_path.insert(0, _Blocked())
for module in ("rclpy", "rclpy.node", "rclpy.duration", "rclpy.executors", "rclpy.parameter", "rclpy.qos", "rclpy.signals",
               "rclpy.exceptions", "rcl_interfaces", "rcl_interfaces.msg", "std_msgs", "std_msgs.msg",
               "diagnostic_msgs", "diagnostic_msgs.msg"):
    sys.modules[module] = _StubModule(module)
