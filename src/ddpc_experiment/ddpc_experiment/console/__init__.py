"""``ddpc console``: an operator console in the browser (docs/operations.md, "The console").

The pure part imports no middleware and no web library, so it is tested without DDS or a browser:
``trends`` (one loop's samples, as the trend draws them), ``fleet_table`` (every loop's row of the overview,
and when a loop went stale), ``settings_form`` (the settings form from what a node declares), ``audit`` (who
changed what, from what to what, at which sample). The adapters are thin: ``ros`` (an rclpy node on standard
ROS 2 interfaces only: topics, parameter services, service introspection, ``/rosout``) and ``pages`` (the
web pages, NiceGUI); ``app`` puts them together (``ddpc console``, ``ros2 run ddpc_experiment ddpc_console``).
"""
