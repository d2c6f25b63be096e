"""
Declaring a node's parameters from one table: description, range, choices, validation.

Each node lists its parameters as :class:`~scope_ros.planning.parameters.Spec` rows (plain
data); :func:`declare` declares them with descriptors (so ``ros2 param describe`` shows the
description and range, and the parameter service refuses out-of-range values) and installs a
callback that refuses values outside a row's choices or failing the node's own
cross-parameter check, with the reason.
"""

import difflib

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)


def descriptor(spec):
    """Return the ParameterDescriptor holding a :class:`Spec` row's description and range."""
    described = ParameterDescriptor(name=spec.name, description=spec.description)
    if spec.choices:
        described.additional_constraints = 'one of: ' + ', '.join(map(str, spec.choices))
    if spec.low is not None and not isinstance(spec.default, bool):
        if isinstance(spec.default, int):
            described.integer_range = [
                IntegerRange(from_value=spec.low, to_value=spec.high, step=1)]
        else:
            described.floating_point_range = [FloatingPointRange(
                from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    return described


def declare(node, specs, cross_check=None):
    """
    Declare ``specs`` on ``node`` and refuse invalid updates with a reason.

    Parameters
    ----------
    node : rclpy.node.Node
        The node to declare them on.
    specs : sequence of Spec
        The parameters.
    cross_check : callable, optional
        ``cross_check(values) -> reason or None`` on the dict of all values as they would be
        after an update; a non-None reason refuses the update.

    Returns
    -------
    dict
        The declared values by name.

    Raises
    ------
    ValueError
        If a starting value (e.g. from a params file) is refused.

    """
    by_name = {spec.name: spec for spec in specs}
    unknown = unknown_overrides(node, by_name)
    if unknown:
        node.get_logger().warning('unknown parameters ignored: ' + '; '.join(unknown))
    for spec in specs:
        node.declare_parameter(spec.name, spec.default, descriptor(spec))

    def current():
        return {name: node.get_parameter(name).value for name in by_name}

    def refusal(updates):
        merged = current()
        merged.update(updates)
        for name, value in updates.items():
            reason = by_name[name].check(value) if name in by_name else None
            if reason:
                return reason
        return cross_check(merged) if cross_check else None

    values = current()
    reason = refusal(values)
    if reason:
        raise ValueError(f'invalid parameters: {reason}')

    def on_set(parameters):
        updates = {p.name: p.value for p in parameters}
        reason = refusal(updates)
        if reason:
            node.get_logger().warning(f'parameter update refused: {reason}')
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values


ROS_PARAMETERS = ('use_sim_time', 'start_type_description_service')
"""Parameters every rclpy node declares itself."""


def unknown_overrides(node, known):
    """
    Return, one line each, the overrides (``-p``, params files) that name no parameter.

    A misspelt name (``num_point``) would otherwise be silently ignored and the default used;
    each line suggests the closest known name.
    """
    # rclpy keeps the node's overrides (from the command line, params files and the
    # constructor) in this attribute and offers no public accessor.
    overrides = getattr(node, '_parameter_overrides', {})
    lines = []
    for name in sorted(overrides):
        if name in known or name in ROS_PARAMETERS or name.startswith('qos_overrides.'):
            continue
        close = difflib.get_close_matches(name, list(known), n=1)
        lines.append(f'{name} (did you mean {close[0]}?)' if close else name)
    return lines
