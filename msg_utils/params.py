"""Declaring node parameters with descriptors, ranges and allowed values, in one table."""
from __future__ import annotations

import array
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
    # A folder name to create under a given folder: never a path that leaves it.
    plain_name: bool = False
    # Fixed for the node's life even where its other parameters may change.
    read_only: bool = False
    # Values refused with their own reason, (value, why) pairs (a plugin that could not
    # be loaded, say), beside choices.
    refused: tuple[tuple[str, str], ...] = ()
    # A list whose default is empty: rclpy types [] as a byte array, so the value's type
    # is left to the value given (a list of numbers), and checked by problem().
    any_list: bool = False
    # The same for a list of names (strings) whose default is empty.
    names_list: bool = False
    # The words a YAML boolean stands for, (for false, for true): rcl reads `-p x:=on` as
    # true, so a string parameter whose choices are on and off takes true and false too.
    bool_words: tuple[str, ...] = ()

    def value_of(self, value):
        """value as the parameter means it: a YAML boolean as its word, an integer given
        for a number as that number (rcl reads `-p sigma:=1` as an integer), an array as
        a list."""
        if self.bool_words and isinstance(value, bool):
            return self.bool_words[value]
        if type(self.default) is float and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        if type(self.default) is list and isinstance(value, (tuple, array.array)):
            return list(value)  # rclpy gives an array parameter as array('d', ...)
        return value

    def declared_value_of(self, value):
        """value_of() of the value rclpy declared it with: a parameter file's `[]` for a
        list is no value there (rcl gives an empty list no type), and means []."""
        if (self.any_list or self.names_list) and value is None:
            return []
        return self.value_of(value)

    @property
    def typed_by_value(self) -> bool:
        """rclpy is to take any type for it (problem() and check() judge the value): a
        list whose default is empty, words a boolean stands for, a number an integer may
        be given for."""
        return self.any_list or self.names_list or bool(self.bool_words) \
            or type(self.default) is float

    def descriptor(self, read_only: bool) -> ParameterDescriptor:
        text = self.description
        if self.choices:
            text += f' One of: {", ".join(self.choices)}.'
        d = ParameterDescriptor(description=text, read_only=read_only or self.read_only,
                                dynamic_typing=self.typed_by_value)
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

    def check(self, value) -> str:
        """Why value is not acceptable at all: its type and range as the descriptor
        enforces them in a node, then problem(). For checking values off the graph
        (the demo checks a learner's overrides before starting any process)."""
        value = self.value_of(value)
        kind = type(self.default)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if kind is list:
            ok = isinstance(value, list)
        else:
            ok = type(value) is kind
        if not ok:
            return (f'{self.name} must be {_TYPE_NAMES.get(kind, kind.__name__)}, got {value!r}'
                    + (' (YAML reads on/off/yes/no as booleans)' if isinstance(value, bool) else ''))
        if self.low is not None and not self.low <= value <= self.high:
            return f'{self.name} must be in [{self.low:g}, {self.high:g}], got {value!r}'
        return self.problem(value)

    def problem(self, value) -> str:
        """Why value is not acceptable, beyond what the descriptor enforces ('' if fine)."""
        value = self.value_of(value)
        if value is None:
            return f'{self.name} has no value (an empty override?)'
        if self.nonempty and not str(value).strip():
            return f'{self.name} must not be empty'
        if self.plain_name and value != '' and plain_name_problem(str(value)):
            return f'{self.name} {plain_name_problem(str(value))}'
        why = dict(self.refused).get(value) if isinstance(value, str) else None
        if why and value not in self.choices:
            return f'{self.name} {value!r} is refused: {why}'
        if self.choices and value not in self.choices:
            return f'{self.name} must be one of {", ".join(self.choices)}; got {value!r}'
        if isinstance(value, float) and value != value:
            return f'{self.name} must be a number, got NaN'
        if self.any_list and not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                     for v in value):
            return f'{self.name} must be a list of numbers, got {value!r}'
        if self.names_list and not all(isinstance(v, str) and v for v in value):
            return f'{self.name} must be a list of names, got {value!r}'
        return ''


# The longest plain name, in bytes: a file name is at most 255, and a run's name also
# names its bag's file (<name>_0.mcap) and may get a numbered variant (<name>-2).
MAX_NAME_BYTES = 200


def plain_name_problem(name: str) -> str:
    """Why name is not a plain folder name (one path component, no escape), or ''."""
    if not name.strip():
        return 'must be a plain folder name, got an empty one'
    if len(name.encode()) > MAX_NAME_BYTES:
        return (f'must be at most {MAX_NAME_BYTES} bytes long (a file name can be 255, and the '
                f'bag and numbered variants add to it), got {len(name.encode())}')
    if name in ('.', '..') or any(c in name for c in '/\\\0') or name != name.strip():
        return f'must be a plain folder name (no /, \\, NUL, . or .., no outer spaces), got {name!r}'
    return ''


_TYPE_NAMES = {bool: 'true or false', int: 'an integer', float: 'a number', str: 'a string',
               list: 'a list'}


def parse_override(text: str):
    """A `-p name:=value` value as rcl reads it: a YAML scalar or list."""
    import yaml

    try:
        value = yaml.safe_load(text) if text.strip() else None
    except yaml.YAMLError:
        return text
    if isinstance(value, str):  # PyYAML wants a dot in 1e-3; rcl reads it as a number
        for kind in (int, float):
            try:
                return kind(value)
            except ValueError:
                pass
    return value


class ParameterError(ValueError):
    """A parameter value the node refuses; the text names the parameter and the problem."""


def problems(specs, values: dict) -> list[str]:
    """Every spec's problem with its value in values (a whole set, checked at once): its
    type and range too, which rclpy does not hold a parameter typed by its value to."""
    return [p for p in (spec.check(values[spec.name]) for spec in specs) if p]


def normalized(specs, values: dict) -> dict:
    """values, each as its parameter means it (ParamSpec.value_of)."""
    by_name = {spec.name: spec for spec in specs}
    return {k: by_name[k].value_of(v) if k in by_name else v for k, v in values.items()}


def defaults(specs) -> dict:
    """{name: default} of a table: what launch files and tests start from."""
    return {spec.name: spec.default for spec in specs}


def given(node) -> set[str]:
    """The parameters given to a node at start (-p name:=value, a parameter file)."""
    # rclpy keeps the start-up overrides only in this attribute; there is no public getter.
    return set(getattr(node, '_parameter_overrides', {}))


def keep(node, name: str, value) -> None:
    """Set a read-only parameter that the node itself keeps (a fact it computes, such as
    a fingerprint): rclpy refuses every set of a read-only parameter, its owner's
    included, and holds the values in this attribute."""
    from rclpy.parameter import Parameter

    node._parameters[name] = Parameter(name, value=value)


def declare_all(node, specs, read_only: bool = False) -> dict:
    """Declare every spec on node and return {name: value}, or raise ParameterError.

    rclpy's own type and range errors are turned into ParameterError too, so a node's
    main() has one exception to report. A parameter given at start that the node
    does not declare is refused by name: rclpy would ignore it, and a misspelt
    `-p max_iteration:=5` would silently run with the default.
    """
    from rclpy.exceptions import ParameterException

    values = {}
    for spec in specs:
        try:
            values[spec.name] = spec.declared_value_of(node.declare_parameter(
                spec.name, spec.default, spec.descriptor(read_only)).value)
        except ParameterException as exc:
            raise ParameterError(f'parameter {spec.name}: {exc}') from None
    found = problems(specs, values)
    if found:
        raise ParameterError('; '.join(found))
    unknown = sorted(given(node) - set(node._parameters))
    if unknown:
        raise ParameterError(f'unknown parameter(s) {", ".join(unknown)}; '
                             f'{node.get_name()} takes: {", ".join(s.name for s in specs)}')
    return values


def help_text(prog: str, doc: str, specs) -> str:
    """A node's --help: usage, what it does (its docstring's first paragraph) and every
    parameter with its type, default, range and description."""
    import textwrap

    summary = ' '.join(doc.strip().split('\n\n')[0].split())
    lines = [f'usage: {prog} [--ros-args -p NAME:=VALUE ...]', '',
             textwrap.fill(summary, 100), '', 'parameters (-p NAME:=VALUE):']
    for spec in specs:
        kind = _TYPE_NAMES.get(type(spec.default), type(spec.default).__name__)
        facts = [kind.replace('an ', '').replace('a ', ''), f'default {spec.default!r}']
        if spec.low is not None:
            whole = isinstance(spec.default, int)
            facts.append(f'{int(spec.low)} to {int(spec.high)}' if whole else
                         f'{spec.low:g} to {spec.high:g}')
        if spec.read_only:
            facts.append('read only')
        text = f'{spec.name} ({", ".join(facts)}): {spec.descriptor(False).description}'
        lines.append(textwrap.fill(text, 100, initial_indent='  ', subsequent_indent='      '))
    return '\n'.join(lines)
