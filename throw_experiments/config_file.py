"""Reading an experiment's YAML config strictly, and the value checks its loaders share:
a mistake in a config is refused with one line saying where, before anything runs."""
from __future__ import annotations

import math
from pathlib import Path

import yaml

from msg_utils.params import plain_name_problem


class ConfigError(ValueError):
    """A config file that cannot be run; the text says where and why."""


class StrictLoader(yaml.SafeLoader):
    """safe_load without aliases (a few hundred bytes of nested aliases expand to
    gigabytes once a label is turned into text) and without duplicate keys (YAML
    keeps the last one silently)."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(None, None, 'aliases (*name) are not accepted',
                                              event.start_mark)
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _value in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                duplicate = key in seen
                seen.add(key)
            except TypeError:
                raise yaml.constructor.ConstructorError(
                    None, None, 'a mapping key must be a plain value', key_node.start_mark) from None
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f'duplicate key {key!r}', key_node.start_mark)
        return super().construct_mapping(node, deep=deep)


def read_yaml(path: Path):
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f'{path}: cannot read ({exc.strerror})') from None
    try:
        text = data.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise ConfigError(f'{path}: not UTF-8 text (byte {exc.start})') from None
    try:
        return yaml.load(text, Loader=StrictLoader)
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path}: not valid YAML ({" ".join(str(exc).split())})') from None


def read_mapping(path: Path) -> dict:
    """The config's top level, which must be a mapping."""
    raw = read_yaml(path)
    if not isinstance(raw, dict):
        raise ConfigError(f'{path}: expected a mapping at the top level')
    return raw


def refuse_unknown_keys(where: str, raw: dict, allowed: set) -> None:
    unknown = set(map(str, raw)) - allowed
    if unknown:
        raise ConfigError(f'{where}: unknown key(s) {", ".join(sorted(unknown))} '
                          f'(allowed: {", ".join(sorted(allowed))})')


def finite_number(where: str, value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f'{where}: `{what}` must be a finite number, got {value!r}')
    return float(value)


def whole_number(where: str, value, what: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(f'{where}: `{what}` must be an integer in [{low}, {high}], '
                          f'got {value!r}')
    return value


def setting(where: str, raw: dict, key: str, low: int, high: int, default=None) -> int:
    """The whole-number setting `key` of a config mapping (default if it is absent)."""
    return whole_number(where, raw.get(key, default), key, low, high)


def text_value(where: str, value, what: str) -> str:
    if not isinstance(value, str):
        raise ConfigError(f'{where}: `{what}` must be a string, got {type(value).__name__}')
    return value


def folder_name(where: str, value) -> str:
    """A config's `name`: the output folder's name, so one plain path component."""
    name = text_value(where, value, 'name')
    problem = plain_name_problem(name)
    if problem:
        raise ConfigError(f'{where}: `name` {problem}')
    return name


def single_target_learner(where: str, algorithm) -> None:
    """A grid or benchmark of one target runs the learners of one target: a contextual
    one is benchmarked on held-out targets (throw_experiments.contextual)."""
    from throw_learner.algorithms import CONTEXTUAL_NAMES

    if algorithm in CONTEXTUAL_NAMES:
        raise ConfigError(f'{where}: {algorithm} is a contextual learner, benchmarked on '
                          'held-out targets (a contextual benchmark config), not on one target')
