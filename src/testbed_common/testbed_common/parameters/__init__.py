"""Parameter schemas: :mod:`.schema` (the rules, pure), :mod:`.files` (parameter files and
``--ros-args`` checked against a schema, pure); the rclpy side is
:mod:`testbed_common.nodes.parameters`.
"""
from .schema import Param, ParamError, REQUIRED, Schema  # noqa: F401
