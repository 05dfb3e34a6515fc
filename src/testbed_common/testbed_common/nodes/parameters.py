"""A node's parameters from its :class:`~testbed_common.parameters.schema.Schema`: declared
with descriptors, checked at start against the parameter files and the command line, logged,
and guarded at run time.

At start (:class:`NodeParameters`): the files and ``-p`` overrides of the process are checked
first (:func:`~testbed_common.parameters.files.gather`: a section that matches no node, an
unknown key, a missing required parameter or a broken rule refuses the start, naming the file,
the key and the rule), then every parameter is declared (dynamic typing: the schema, not
rclpy, checks types, so an integer given for a double is accepted and a refusal names the
rule), and the effective values are logged with their sources.

At run time (``ros2 param set``): a read-only parameter is refused by rclpy (its descriptor
says so); a settable one is checked against its rule, then handed to the node's ``apply``
callback, which checks the combination (the node's own cross-parameter rules) and stages the
change for its next period, or refuses it with the rule. Nothing is accepted and ignored.
"""
import sys

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)

from testbed_common.parameters.files import gather, parse_ros_args
from testbed_common.parameters.schema import ParamError


def descriptor(name, p):
    """The ROS ParameterDescriptor of schema entry ``p``.

    The numeric range goes into the descriptor of a read-only parameter only: rclpy checks a
    descriptor's range itself, before the node's callback, and refuses with a reason of its
    own ('out of range. Min: ...') instead of the schema's rule; a settable parameter's range
    is in ``additional_constraints`` (the rule) and checked by the schema.
    """
    extra = {}
    if p.settable:
        pass
    elif p.kind == 'double' and p.ge is not None and p.le is not None:
        extra['floating_point_range'] = [FloatingPointRange(
            from_value=float(p.ge), to_value=float(p.le), step=0.0)]
    elif p.kind == 'integer' and p.ge is not None and p.le is not None:
        extra['integer_range'] = [IntegerRange(from_value=int(p.ge), to_value=int(p.le),
                                               step=1)]
    unit = f' [{p.unit}]' if p.unit else ''
    return ParameterDescriptor(
        name=name, description=p.description + unit, additional_constraints=p.rule(),
        read_only=not p.settable, dynamic_typing=True, **extra)


def _value(v):
    """rclpy's parameter value as plain Python (arrays as lists)."""
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return list(v)


class NodeParameters:
    """Declare, check and guard ``schema``'s parameters on ``node``.

    Args:
        node: the rclpy node (constructed, before any parameter is declared).
        schema: its Schema.
        apply: ``apply(changes) -> ''`` or the reason a run-time change is refused;
            ``changes`` is ``{name: normalized value}`` of one set request (one parameter, or
            several set atomically), each already within its own rule. None: no parameter
            is settable in practice (every change refused).
        argv: the process's arguments (default ``sys.argv``).
        overrides: ``{name: value}`` the node was constructed with in code (tests).

    Attributes:
        values: ``{name: value}`` in effect (normalized types).
        origin: ``{name: source}``: the file, 'command line' or 'built-in default'.
    """

    def __init__(self, node, schema, apply=None, argv=None, overrides=None):
        self.node = node
        self.schema = schema
        self.apply = apply
        fqn = node.get_fully_qualified_name()
        given, origin = gather(schema, fqn, parse_ros_args(sys.argv if argv is None else argv),
                               overrides)
        for name, value in given.items():      # the file's name in the message, not rclpy's
            if name in schema:
                schema.check(name, value, origin[name])
        for name, p in schema:
            node.declare_parameter(name, None if p.required else p.default,
                                   descriptor(name, p))
        actual = {name: _value(node.get_parameter(name).value) for name in schema.params}
        for name, value in actual.items():
            if name not in origin and value is not None:
                origin[name] = ('parameter overrides' if value != schema[name].default
                                else 'built-in default')
        self.values, self.origin = schema.resolve(
            {n: v for n, v in actual.items() if v is not None}, origin)
        node.add_on_set_parameters_callback(self._on_set)

    def error(self, exc):
        """A :class:`ParamError` for ``exc``, a node's own (cross-parameter) check whose message
        starts with the parameter's name ('rate_hz: ...'), prefixed with where that parameter
        came from (its file, 'command line', 'built-in default'), so that a refusal at start
        names the file as the schema's own checks do.
        """
        text = str(exc)
        name = text.split(':', 1)[0].strip()
        source = self.origin.get(name)
        return ParamError(f'{source}: {text}' if source else text)

    def log_effective(self):
        """One log entry: every parameter's value and where it came from."""
        width = max(len(n) for n in self.values)
        lines = [f'  {n:<{width}} = {_show(v)}   ({self.origin.get(n, "?")})'
                 for n, v in self.values.items()]
        self.node.get_logger().info('effective parameters:\n' + '\n'.join(lines))

    def _on_set(self, params):
        changes = {}
        for prm in params:
            why = self.schema.refuse_change(prm.name, _value(prm.value))
            if why:
                return SetParametersResult(successful=False, reason=why)
            changes[prm.name], _ = self.schema[prm.name].normalize(_value(prm.value))
        why = self.apply(changes) if self.apply is not None else 'no run-time changes'
        if why:
            return SetParametersResult(successful=False, reason=why)
        self.values.update(changes)
        for name in changes:
            self.origin[name] = 'set at run time'
        return SetParametersResult(successful=True)


def _show(v):
    if isinstance(v, float):
        text = f'{v:g}'     # 1.0 stays 1.0: the type matters in a parameter file
        return text if any(c in text for c in '.einf') else text + '.0'
    if isinstance(v, list):
        return '[' + ', '.join(_show(x) for x in v) + ']'
    return repr(v) if isinstance(v, str) else str(v)


__all__ = ['descriptor', 'NodeParameters', 'ParamError']
