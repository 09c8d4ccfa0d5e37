"""Learners of one's own: ask/tell classes installed by any package, found through the
entry-point group `ball_throw.algorithms` (the packaging convention pytest's plugins
use), and checked before they are used.

A plugin is a subclass of EpisodicSearch (base.py) that implements _update(), is
named by its `name` (the entry point's name), and takes `dim` and the settings every
learner takes (num_samples, max_iterations, tolerance, seed) besides its own
hyperparameters, each with a default that is a bool, an int, a float or a string
(they become node parameters `<name>.<hyperparameter>`, goal and config settings).
In its pyproject.toml:

    [project.entry-points."ball_throw.algorithms"]
    cem = "my_learner:CrossEntropy"

A plugin that breaks this is not registered; using its name says why.
"""
from __future__ import annotations

import inspect
import math
import re

import numpy as np

from throw_learner.algorithms.base import COMMON, EpisodicSearch

GROUP = 'ball_throw.algorithms'
KINDS = (bool, int, float, str)


def own_hyperparameters(cls) -> dict:
    """{name: default} of what a class's constructor takes besides COMMON."""
    params = inspect.signature(cls.__init__).parameters
    return {p.name: p.default for p in params.values()
            if p.name not in ('self', *COMMON) and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)}


def interface_problem(cls, name: str, taken) -> str:
    """Why `cls` cannot be the learner `name` ('' if it can), `taken` the names in use."""
    if not inspect.isclass(cls) or not issubclass(cls, EpisodicSearch):
        return f'{cls!r} is not a subclass of throw_learner.algorithms.EpisodicSearch'
    if not re.fullmatch(r'[a-z][a-z0-9_]*', name):
        return 'its name must be lower-case letters, digits and _, starting with a letter'
    if name in taken:
        return f'{name} is taken by a built-in learner (which runs under that name)'
    if getattr(cls, 'name', None) != name:
        return f'its class says name = {getattr(cls, "name", None)!r}, its entry point {name!r}'
    if cls._update is EpisodicSearch._update:
        return 'it does not implement _update(thetas, rewards, landings)'
    params = inspect.signature(cls.__init__).parameters
    takes_kw = any(p.kind == p.VAR_KEYWORD for p in params.values())
    missing = [c for c in COMMON if c not in params and not takes_kw]
    if missing:
        return f'its constructor does not take {", ".join(missing)}'
    for hyper, default in own_hyperparameters(cls).items():
        problem = default_problem(default)
        if problem:
            return f'its hyperparameter {hyper} needs a default that is {problem} (got {default!r})'
    return trial_problem(cls)


def default_problem(default) -> str:
    """What a hyperparameter's default must be that it is not ('' if fine): a value a ROS
    parameter holds (an int within int64, a finite float)."""
    if default is inspect.Parameter.empty or type(default) not in KINDS:
        return 'a bool, an int, a float or a string'
    if type(default) is int and not -2 ** 63 <= default < 2 ** 63:
        return 'an int within 64 bits'
    if type(default) is float and not math.isfinite(default):
        return 'a finite float'
    return ''


def trial_problem(cls) -> str:
    """What goes wrong in one small iteration of the class, as a run would use it."""
    try:
        algo = cls(dim=3, num_samples=4, max_iterations=2, tolerance=0.0, seed=0)
        thetas = algo.ask()
        if np.shape(thetas) != (4, 3) or not np.isfinite(thetas).all():
            return f'ask() gave {np.shape(thetas)} vectors, not 4 finite ones of 3 numbers'
        algo.tell(thetas, -np.sum(np.asarray(thetas) ** 2, axis=1), np.zeros((4, 2)))
        if not isinstance(algo.stop(), dict) or np.shape(algo.final_policy) != (3,):
            return 'stop() is not a dict, or final_policy not a vector of dim numbers'
        again = cls(seed=0, **algo.params())
        if again.params() != algo.params():
            return 'params() does not rebuild the same learner'
        state = algo.state()
        again.restore(state)
    except Exception as exc:  # noqa: BLE001 - a plugin's fault of any kind is reported
        return f'one iteration of it failed: {type(exc).__name__}: {exc}'
    return ''


def load(taken) -> tuple[dict, dict]:
    """({name: class} of the installed plugins that keep the interface, {name: why} of
    those that do not)."""
    from importlib.metadata import entry_points

    found, refused = {}, {}
    for point in entry_points(group=GROUP):
        try:
            cls = point.load()
        except Exception as exc:  # noqa: BLE001 - an installed package's import error
            refused[point.name] = f'its entry point {point.value} does not load: ' \
                                  f'{type(exc).__name__}: {exc}'
            continue
        problem = interface_problem(cls, point.name, taken)
        if problem:
            refused[point.name] = f'the learner {point.name} ({point.value}) breaks the ask/tell ' \
                                  f'interface: {problem}'
        else:
            found[point.name] = cls
    return found, refused
