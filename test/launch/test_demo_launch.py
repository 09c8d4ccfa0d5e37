"""launch/demo.launch.py, run against stand-ins for `launch` and `launch_ros` (which
PyPI does not have): the description it builds starts what the demo starts, wired as
the demo wires it."""
from pathlib import Path

import pytest

from msg_utils.params import defaults
from throw_learner.interface import PARAMS as LEARNER_PARAMS

LAUNCH = Path(__file__).resolve().parents[2] / 'launch' / 'demo.launch.py'


@pytest.fixture
def description(launch_file):
    return launch_file(LAUNCH)


def test_it_starts_the_simulator_the_recorder_and_the_learner_and_ends_with_the_learner(
        description):
    actions = description.args[0]
    nodes = {a.kwargs['executable']: a for a in actions if type(a).__name__ == 'Node'}
    assert set(nodes) == {'throw_sim', 'throw_record', 'throw_learner'}
    stop = next(a for a in actions if type(a).__name__ == 'RegisterEventHandler')
    on_exit = stop.args[0]
    assert on_exit.kwargs['target_action'] is nodes['throw_learner']
    assert [type(a).__name__ for a in on_exit.kwargs['on_exit']] == ['Shutdown']


def test_the_learner_is_wired_as_the_demo_wires_it_and_takes_every_parameter(description):
    actions = description.args[0]
    learner = next(a for a in actions if a.kwargs.get('executable') == 'throw_learner')
    params = learner.kwargs['parameters'][0]
    assert params['publish_mean'] is True and params['recorder'] == '/throw_record'
    declared = {a.args[0]: a.kwargs['default_value'] for a in actions
                if type(a).__name__ == 'DeclareLaunchArgument'}
    for name, default in defaults(LEARNER_PARAMS).items():
        if name in ('publish_mean', 'recorder', 'bag', 'run_name') or isinstance(default, list):
            continue  # wired by the demo, or a list (a launch argument is text)
        text = str(default).lower() if isinstance(default, bool) else str(default)
        assert declared[name] == text, name  # the learner's own default, as text
        assert params[name].args == (name,)  # passed through from its launch argument
