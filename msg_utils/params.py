"""Declaring node parameters with descriptors, ranges and allowed values, in one table."""
from __future__ import annotations

from dataclasses import dataclass

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: object
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    nonempty: bool = False

    def descriptor(self, read_only: bool) -> ParameterDescriptor:
        text = self.description
        if self.choices:
            text += f' One of: {", ".join(self.choices)}.'
        d = ParameterDescriptor(description=text, read_only=read_only)
        if self.low is not None and isinstance(self.default, bool):
            raise TypeError(f'{self.name}: a bool parameter takes no range')
        if self.low is not None and isinstance(self.default, int):
            d.integer_range = [IntegerRange(from_value=int(self.low), to_value=int(self.high), step=0)]
        elif self.low is not None:
            d.floating_point_range = [FloatingPointRange(from_value=float(self.low),
                                                         to_value=float(self.high), step=0.0)]
        if self.choices:
            d.additional_constraints = 'one of: ' + ', '.join(self.choices)
        return d

    def problem(self, value) -> str:
        """Why value is not acceptable, beyond what the descriptor enforces ('' if fine)."""
        if value is None:
            return f'{self.name} has no value (an empty override?)'
        if self.nonempty and not str(value).strip():
            return f'{self.name} must not be empty'
        if self.choices and value not in self.choices:
            return f'{self.name} must be one of {", ".join(self.choices)}; got {value!r}'
        if isinstance(value, float) and value != value:
            return f'{self.name} must be a number, got NaN'
        return ''


class ParameterError(ValueError):
    """A parameter value the node refuses; the text names the parameter and the problem."""


def declare_all(node, specs, read_only: bool = False) -> dict:
    """Declare every spec on node and return {name: value}, or raise ParameterError.

    rclpy's own type and range errors are turned into ParameterError too, so a node's
    main() has one exception to report.
    """
    from rclpy.exceptions import ParameterException

    values = {}
    for spec in specs:
        try:
            values[spec.name] = node.declare_parameter(
                spec.name, spec.default, spec.descriptor(read_only)).value
        except ParameterException as exc:
            raise ParameterError(f'parameter {spec.name}: {exc}') from None
        problem = spec.problem(values[spec.name])
        if problem:
            raise ParameterError(problem)
    return values
