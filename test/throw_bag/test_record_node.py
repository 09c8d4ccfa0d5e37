"""The recorder's bag names (throw_bag/record_node.py), without ROS."""
import pytest



def test_a_recorder_with_no_run_name_takes_the_next_free_name_of_its_second(tmp_path, monkeypatch):
    import time

    from throw_bag.record_node import ThrowRecordNode

    monkeypatch.setattr(time, 'strftime', lambda fmt: 'run_20261218-140000')
    v = {'run_name': '', 'results': '', 'bag_dir': str(tmp_path), 'chunk_size': 1024,
         'compression': 'none'}
    first, second = ThrowRecordNode.new_bag(v), ThrowRecordNode.new_bag(v)
    assert (first.directory.name, second.directory.name) == ('run_20261218-140000',
                                                             'run_20261218-140000-2')
    first.close(), second.close()
    from msg_utils.params import ParameterError

    with pytest.raises(ParameterError, match='already exists'):  # a name given is never taken over
        ThrowRecordNode.new_bag({**v, 'run_name': 'run_20261218-140000'})
