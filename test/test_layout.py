"""The structure: top-level packages import one way, and each name has one home."""
import ast
import inspect
from pathlib import Path

import pytest

from throw_learner import interface as learner
from throw_learner.algorithms import ALGORITHMS, COMMON, hyperparameters

ROOT = Path(__file__).resolve().parent.parent
# The README's order: each package may import only those before it.
ORDER = ('msg_utils', 'throw_sim', 'throw_learner', 'throw_bag', 'throw_viz', 'throw_system')


def imported_packages(path: Path):
    """(line, top-level package) of every import in a file, function bodies included."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name.split('.')[0]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.lineno, node.module.split('.')[0]


@pytest.mark.parametrize('package', ORDER)
def test_packages_import_only_those_below_them(package):
    rank = ORDER.index(package)
    upward = [f'{path.relative_to(ROOT)}:{line} imports {name}'
              for path in sorted((ROOT / package).glob('*.py'))
              for line, name in imported_packages(path)
              if name in ORDER and ORDER.index(name) > rank]
    assert upward == []


def test_the_layout_check_would_see_an_upward_import(tmp_path):
    bad = tmp_path / 'bad.py'
    bad.write_text('def f():\n    from throw_bag.writer import BagWriter\n')
    assert list(imported_packages(bad)) == [(2, 'throw_bag')]


def test_matplotlib_backend_is_chosen_in_one_place():
    uses = [str(p.relative_to(ROOT)) for package in ORDER for p in (ROOT / package).glob('*.py')
            if 'matplotlib.use(' in p.read_text()]
    assert uses == ['throw_sim/render.py']


def test_every_hyperparameter_has_one_spelling_in_node_and_constructors():
    node = {spec.name for spec in learner.HYPERPARAMS}
    taken = {name for algo in ALGORITHMS for name in hyperparameters(algo)}
    assert node == taken
    run = {spec.name for spec in learner.RUN_PARAMS} - {'algorithm'}
    assert run == set(COMMON) - {'dim'}


def test_node_defaults_are_the_constructors_where_only_one_algorithm_takes_them():
    for spec in learner.HYPERPARAMS:
        owners = [a for a in ALGORITHMS if spec.name in hyperparameters(a)]
        if len(owners) == 1:
            default = inspect.signature(ALGORITHMS[owners[0]].__init__).parameters[spec.name].default
            assert spec.default == default, spec.name


def test_launch_file_takes_its_defaults_from_the_learner_table():
    text = (ROOT / 'launch' / 'demo.launch.py').read_text()
    assert 'from throw_learner.interface import PARAMS' in text
    assert "'lam'" not in text and "'7.0'" not in text
