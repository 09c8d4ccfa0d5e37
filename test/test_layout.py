"""The structure: top-level packages import one way, floor by floor, with no circle."""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# The README's layout: each package may import only packages on floors below its own
# (msg_utils and throw_protocols share the ground floor, the simulator and the learner a
# floor, throw_experiments and throw_bag a floor, and import neither each other;
# bench, the benchmarks, is on top).
FLOORS = {'msg_utils': 0, 'throw_protocols': 0, 'throw_contract': 1, 'throw_sim': 2,
          'throw_learner': 2, 'throw_robot': 3, 'throw_experiments': 4, 'throw_bag': 4,
          'throw_viz': 5, 'throw_system': 6, 'bench': 7}


def imported_packages(path: Path):
    """(line, top-level package) of every import in a file, function bodies included."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name.split('.')[0]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.lineno, node.module.split('.')[0]


@pytest.mark.parametrize('package', FLOORS)
def test_packages_import_only_those_below_them(package):
    wrong = [f'{path.relative_to(ROOT)}:{line} imports {name}'
             for path in sorted((ROOT / package).rglob('*.py'))
             for line, name in imported_packages(path)
             if name in FLOORS and name != package and FLOORS[name] >= FLOORS[package]]
    assert wrong == []


def test_the_layout_check_would_see_an_upward_import(tmp_path):
    bad = tmp_path / 'bad.py'
    bad.write_text('def f():\n    from throw_bag.writer import BagWriter\n')
    assert list(imported_packages(bad)) == [(2, 'throw_bag')]


def test_every_package_of_the_code_is_on_a_floor():
    packages = {p.parent.name for p in ROOT.glob('*/__init__.py')}
    assert packages == set(FLOORS)


def test_no_package_holds_more_than_two_fifths_of_the_code_and_no_file_600_lines():
    lines = {p: sum(len(f.read_text().splitlines()) for f in (ROOT / p).rglob('*.py'))
             for p in FLOORS}
    assert max(lines.values()) <= 0.4 * sum(lines.values()), lines
    long = [str(f.relative_to(ROOT)) for p in FLOORS for f in (ROOT / p).rglob('*.py')
            if len(f.read_text().splitlines()) > 600]
    assert long == []


def test_figures_are_drawn_headless_whatever_the_display(tmp_path):
    """The one matplotlib set-up (throw_sim.render.pyplot) picks a backend that needs no
    screen, so a figure is written with DISPLAY pointing nowhere."""
    import os
    import subprocess
    import sys

    code = ('from msg_utils.plots import pyplot; plt = pyplot(); import matplotlib; '
            'fig, ax = plt.subplots(); fig.savefig("f.png"); print(matplotlib.get_backend())')
    env = {k: v for k, v in os.environ.items() if k != 'MPLBACKEND'}
    done = subprocess.run([sys.executable, '-c', code], cwd=tmp_path, env={**env, 'DISPLAY': ':99'},
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.strip().lower() == 'agg', done.stderr
    assert (tmp_path / 'f.png').read_bytes()[:4] == b'\x89PNG'


# Everything outside test/ that is code: the packages, the benchmarks, the examples, the
# launch file.
CODE = (*FLOORS, 'examples', 'launch')


def test_no_function_is_over_60_lines_and_no_class_over_20_methods_outside_the_tests():
    long, big = [], []
    for path in sorted(p for folder in CODE for p in (ROOT / folder).rglob('*.py')):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if node.end_lineno - node.lineno + 1 > 60:
                    long.append(f'{path.relative_to(ROOT)}:{node.lineno} {node.name}')
            elif isinstance(node, ast.ClassDef):
                methods = [n for n in node.body if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]
                if len(methods) > 20:
                    big.append(f'{path.relative_to(ROOT)}:{node.lineno} {node.name} ({len(methods)})')
    assert long == [] and big == []


def test_the_algorithms_stand_alone_without_ros_or_the_simulator():
    import subprocess
    import sys

    code = ('import sys, throw_learner.algorithms; '
            'print(sorted(m for m in ("rclpy", "throw_sim", "throw_contract", "ball_throw_interfaces") '
            'if m in sys.modules))')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.strip() == '[]', done.stdout + done.stderr


def test_the_learner_knows_no_model_it_imports_nothing_of_the_simulator():
    """What a learner knows of a model it learns from its servers (their parameters and
    answers); what knows the simulator's models is handed to its nodes from above."""
    found = [f'{path.relative_to(ROOT)}:{line}'
             for path in sorted((ROOT / 'throw_learner').rglob('*.py'))
             for line, name in imported_packages(path) if name == 'throw_sim']
    assert found == []


def test_the_checkpoint_names_no_learner_each_checks_its_own_state():
    """The checkpoint stores and checks generic structure; what a learner's state must be
    (its STATE's kinds, its invariants, the packages its objects come from) is the
    learner's own (throw_learner/algorithms/state.py), a plugin's as a built-in one's."""
    import re

    from throw_learner.algorithms import BUILT_IN

    tree = ast.parse((ROOT / 'throw_learner' / 'checkpoint.py').read_text())
    words = ' '.join([n.value for n in ast.walk(tree)
                      if isinstance(n, ast.Constant) and isinstance(n.value, str)]
                     + [n.id for n in ast.walk(tree) if isinstance(n, ast.Name)]
                     + [n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)])
    named = sorted(name for name in (*BUILT_IN, 'cma') if re.search(rf'\b{name}\b', words))
    modules = sorted(node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
                     and (node.module or '').startswith('throw_learner.algorithms.')
                     and node.module.rsplit('.', 1)[1] not in ('base', 'state'))
    assert named == [] and modules == []


# where an engine's or an evaluator's answer is used: each is called by its one declared
# signature (throw_protocols), never probed for what it has
CALLERS = ('throw_sim/serving.py', 'throw_sim/sim_node.py', 'throw_sim/engines.py',
           'throw_learner/run.py', 'throw_learner/algorithms/__init__.py',
           'throw_learner/fanout_evaluator.py', 'throw_learner/algorithms/gn.py')


def test_the_rooms_meet_at_declared_protocols_with_no_capability_probe():
    import dataclasses
    import typing

    import throw_protocols as p

    for protocol in (p.Engine, p.Evaluator, p.Pending):
        assert typing.Protocol in protocol.__mro__, protocol
    assert dataclasses.is_dataclass(p.Evaluated) and p.Evaluated.__dataclass_params__.frozen
    probes = []
    for name in CALLERS:
        for node in ast.walk(ast.parse((ROOT / name).read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and (
                    node.func.id == 'hasattr' or (node.func.id == 'getattr' and len(node.args) > 2)):
                probes.append(f'{name}:{node.lineno}')
    assert probes == []
