"""Stand-ins for `launch` and `launch_ros` (which PyPI does not have): a launch file's
generate_launch_description() builds Recorded actions, which keep what they were built with."""
import runpy
import sys
import types

import pytest


class Recorded:
    """Any launch action or substitution: keeps what it was built with."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


@pytest.fixture
def launch_file(monkeypatch):
    """launch_file(path) -> the description its generate_launch_description() builds."""
    modules = {}
    for name in ('launch', 'launch.actions', 'launch.event_handlers', 'launch.substitutions',
                 'launch_ros', 'launch_ros.actions'):
        modules[name] = types.ModuleType(name)
        monkeypatch.setitem(sys.modules, name, modules[name])
    for module, names in (('launch', ['LaunchDescription']),
                          ('launch.actions', ['DeclareLaunchArgument', 'RegisterEventHandler',
                                              'Shutdown']),
                          ('launch.event_handlers', ['OnProcessExit']),
                          ('launch.substitutions', ['LaunchConfiguration']),
                          ('launch_ros.actions', ['Node'])):
        for name in names:
            setattr(modules[module], name, type(name, (Recorded,), {}))
    return lambda path: runpy.run_path(str(path))['generate_launch_description']()
