"""Parameter tables (msg_utils/params.py)."""
from msg_utils.params import ParamSpec, parse_override, plain_name_problem


def test_param_spec_checks_types_ranges_choices_and_plain_names():
    spec = ParamSpec('n', 3, 'x', 1, 10)
    assert spec.check(5) == '' and 'in [1, 10]' in spec.check(11)
    assert 'an integer' in spec.check('five') and 'a number' in ParamSpec('f', 1.0, '').check('a')
    assert ParamSpec('f', 1.0, '', 0.0, 2.0).check(1) == ''
    choice = ParamSpec('mode', 'contents', '', choices=('none', 'contents'))
    assert 'booleans' in choice.check(parse_override('off'))
    assert plain_name_problem('run1') == ''
    for bad in ('..', '.', 'a/b', '../x', ' x', 'a\\b', ''):
        assert plain_name_problem(bad), bad


def test_overrides_are_read_as_rcl_reads_them():
    assert parse_override('1e-3') == 0.001 and isinstance(parse_override('3'), int)
    assert parse_override("['/a', '/b']") == ['/a', '/b'] and parse_override('true') is True
    assert parse_override('') is None and parse_override('a: [b') == 'a: [b'


def test_help_lists_every_parameter_with_its_type_default_and_range():
    from msg_utils.params import help_text

    specs = (ParamSpec('count', 3, 'How many.', 1, 1_000_000),
             ParamSpec('rate', 0.5, 'How fast.', 0.0, 2.0, read_only=True),
             ParamSpec('mode', 'a', 'Which.', choices=('a', 'b')))
    text = help_text('node', 'A node.\n\nMore.', specs)
    assert text.startswith('usage: node [--ros-args -p NAME:=VALUE ...]\n\nA node.\n')
    assert 'More.' not in text
    assert '  count (integer, default 3, 1 to 1000000): How many.' in text
    assert '  rate (number, default 0.5, 0 to 2, read only): How fast.' in text
    assert '  mode (string, default ' in text and 'One of: a, b.' in text


def test_a_node_refuses_a_parameter_it_does_not_declare_and_a_bad_value(rclpy_context):
    import pytest
    from rclpy.parameter import Parameter

    from msg_utils.params import ParameterError, declare_all

    specs = (ParamSpec('count', 3, 'How many.', 1, 10),)
    for overrides, says in (([Parameter('cuont', value=4)], 'unknown parameter(s) cuont'),
                            ([Parameter('count', value=40)], 'parameter count')):
        node = rclpy_context.create_node('params_test', parameter_overrides=overrides)
        try:
            with pytest.raises(ParameterError, match=r'.*') as err:
                declare_all(node, specs)
            assert says in str(err.value)
        finally:
            node.destroy_node()
    node = rclpy_context.create_node('params_test')
    assert declare_all(node, specs) == {'count': 3}
    node.destroy_node()


def test_a_node_takes_an_integer_for_a_number_and_on_off_for_words(rclpy_context):
    """rcl reads `-p sigma:=1` as an integer and `-p noise:=on` as true: both mean what
    the user wrote; a value of another kind is still refused, naming it."""
    import pytest
    from rclpy.parameter import Parameter

    from msg_utils.params import ParameterError, declare_all

    specs = (ParamSpec('sigma', 0.5, 'A spread.', 0.0, 10.0),
             ParamSpec('noise', 'auto', 'Noisy?', choices=('auto', 'on', 'off'),
                       bool_words=('off', 'on')))
    node = rclpy_context.create_node('params_test', parameter_overrides=[
        Parameter('sigma', value=1), Parameter('noise', value=True)])
    try:
        values = declare_all(node, specs)
        assert values == {'sigma': 1.0, 'noise': 'on'} and type(values['sigma']) is float
    finally:
        node.destroy_node()
    for value, says in ((20, 'sigma must be in [0, 10], got 20.0'),
                        ('big', 'sigma must be a number')):
        node = rclpy_context.create_node('params_test', parameter_overrides=[
            Parameter('sigma', value=value)])
        try:
            with pytest.raises(ParameterError, match=r'.*') as err:
                declare_all(node, specs)
            assert says in str(err.value), str(err.value)
        finally:
            node.destroy_node()


def test_an_empty_list_of_a_parameter_file_is_an_empty_list():
    """rcl gives a parameter file's `[]` no type: rclpy reads it as no value."""
    from msg_utils.params import ParamSpec

    assert ParamSpec('limits', [], '', any_list=True).declared_value_of(None) == []
    assert ParamSpec('names', [], '', names_list=True).declared_value_of(None) == []
    assert ParamSpec('x', 1.0, '').declared_value_of(None) is None
    # elsewhere (a goal's JSON, a config) None stays None, and is refused as not a list
    assert ParamSpec('limits', [], '', any_list=True).value_of(None) is None
