"""Checkpoints: a run resumed from any iteration is the run that never stopped, and
a checkpoint that is missing, truncated, corrupt or foreign is refused by name."""
import json
import pickle

import numpy as np
import pytest

from throw_learner import checkpoint
from throw_learner.algorithms import ALGORITHMS, make_algorithm, run
from throw_learner.checkpoint import CheckpointError
from throw_sim.model import BatchEvaluator, ThrowConfig
from support import own

ITERATIONS = 7


def trace(algo):
    return [(h.iteration, h.evaluations, h.mean_return, h.min_return, h.max_return)
            for h in algo.history], algo.mean.copy(), algo.cov.copy()


def assert_same_run(a, b):
    (ha, ma, ca), (hb, mb, cb) = trace(a), trace(b)
    assert ha == hb
    np.testing.assert_array_equal(ma, mb)
    np.testing.assert_array_equal(ca, cb)
    assert a.stop() == b.stop() and a.evaluations == b.evaluations


@pytest.mark.parametrize('name', sorted(ALGORITHMS))
def test_resume_at_every_iteration_is_bit_identical(name, tmp_path):
    evaluator = BatchEvaluator(ThrowConfig())
    settings = dict(dim=10, seed=5, num_samples=6, max_iterations=ITERATIONS, tolerance=0.0,
                    **own(name))
    whole = make_algorithm(name, **settings)
    run(whole, evaluator)
    assert len(whole.history) == ITERATIONS
    for stop_after in range(1, ITERATIONS):
        part = make_algorithm(name, **settings)
        run(part, evaluator, should_stop=lambda part=part, n=stop_after: len(part.history) >= n)
        checkpoint.save(tmp_path, part, {'model': {'kp': 1.0}})
        del part
        resumed, meta = checkpoint.load(tmp_path)
        assert meta['iteration'] == stop_after and meta['run'] == {'model': {'kp': 1.0}}
        run(resumed, evaluator)
        assert_same_run(resumed, whole)


def test_the_file_is_replaced_whole(tmp_path):
    algo = make_algorithm('em', dim=10, num_samples=4)
    run(algo, BatchEvaluator(ThrowConfig()), should_stop=lambda: len(algo.history) >= 2)
    checkpoint.save(tmp_path, algo)
    assert sorted(p.name for p in tmp_path.iterdir()) == [checkpoint.FILE]


def saved(tmp_path, name='cmaes'):
    algo = make_algorithm(name, dim=10, num_samples=4)
    run(algo, BatchEvaluator(ThrowConfig()), should_stop=lambda: len(algo.history) >= 2)
    return checkpoint.save(tmp_path, algo)


def rewrite(path, **members):
    with np.load(path) as npz:
        content = {k: npz[k] for k in npz.files}
    content.update(members)
    with open(path, 'wb') as f:
        np.savez(f, **content)


def meta_bytes(meta):
    return np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)


class Evil:
    def __reduce__(self):
        import os
        return (os.system, ('true',))


def corrupt_cases():
    def truncate(path):
        path.write_bytes(path.read_bytes()[:len(path.read_bytes()) // 2])

    def flip(path):
        data = bytearray(path.read_bytes())
        data[len(data) // 3] ^= 0xFF
        path.write_bytes(bytes(data))

    def foreign_format(path):
        meta = checkpoint.read_meta(path.parent)
        rewrite(path, meta=meta_bytes({**meta, 'format': 'somebody.else/3'}))

    def unknown_algorithm(path):
        meta = checkpoint.read_meta(path.parent)
        rewrite(path, meta=meta_bytes({**meta, 'algorithm': 'sgd'}))

    def bad_params(path):
        meta = checkpoint.read_meta(path.parent)
        rewrite(path, meta=meta_bytes({**meta, 'params': {**meta['params'], 'lam': 1}}))

    def other_library(path):
        meta = checkpoint.read_meta(path.parent)
        rewrite(path, meta=meta_bytes({**meta, 'libraries': {'cma': '0.0.1'}}))

    def code_in_the_pickle(path):
        rewrite(path, **{'o:es': np.frombuffer(pickle.dumps(Evil()), dtype=np.uint8)})

    def not_a_zip(path):
        path.write_bytes(b'hello')

    def missing_member(path):
        with np.load(path) as npz:
            content = {k: npz[k] for k in npz.files if k != 'a:cov'}
        with open(path, 'wb') as f:
            np.savez(f, **content)

    def header_mismatch(path):
        meta = checkpoint.read_meta(path.parent)
        rewrite(path, meta=meta_bytes({**meta, 'iteration': 9}))

    return [(truncate, 'truncated or corrupt'), (flip, 'truncated or corrupt'),
            (foreign_format, 'not a ball_throw checkpoint'),
            (unknown_algorithm, "unknown algorithm 'sgd'"),
            (bad_params, 'do not build an algorithm'),
            (other_library, 'was written with'),
            (code_in_the_pickle, 'refers to posix.system'),
            (not_a_zip, 'truncated or corrupt'),
            (missing_member, 'lacks cov'),
            (header_mismatch, 'rows of 7 numbers (iteration, evaluations, returns, failures, spread), as '
             'its header says')]


@pytest.mark.parametrize('damage, says', corrupt_cases(), ids=lambda x: getattr(x, '__name__', ''))
def test_a_bad_checkpoint_is_refused_with_one_line(tmp_path, damage, says):
    path = saved(tmp_path)
    damage(path)
    with pytest.raises(CheckpointError) as info:
        checkpoint.load(tmp_path)
    assert says in str(info.value) and '\n' not in str(info.value)


def test_a_folder_without_a_checkpoint_is_refused(tmp_path):
    with pytest.raises(CheckpointError, match='has no checkpoint'):
        checkpoint.load(tmp_path)


# ---- every member and every stored setting of a real checkpoint, edited

SCALARS = ['abc', None, -1, 2 ** 70, 1e308, float('nan'), float('inf'), True, [], {}, [1, 'a']]


def arrays_like(value):
    """Edits of an array member: of strings, of another shape, empty, NaN, negative, ints."""
    value = np.asarray(value)
    yield np.array(['x'] * max(1, value.size))
    yield np.zeros(value.shape + (2,))
    yield np.zeros((0,) + value.shape[1:])
    yield np.append(value.ravel(), 1.0)
    yield np.full(value.shape, np.nan)
    yield -np.abs(value.astype(float)) - 1
    yield np.ones(value.shape, dtype=np.int64)


def edited_meta(meta):
    """(where, meta with one entry replaced or removed), for every entry at every level
    (the settings, the run's facts, the scalar state and the generator's state
    included)."""
    def walk(node, path):
        for key in list(node):
            yield path + (key,)
            if isinstance(node[key], dict):
                yield from walk(node[key], path + (key,))

    for path in walk(meta, ()):
        if path == ('format',):
            continue
        for value in SCALARS + ['remove']:
            edited = json.loads(json.dumps(meta))
            parent = edited
            for key in path[:-1]:
                parent = parent[key]
            if value == 'remove':
                del parent[path[-1]]
            else:
                parent[path[-1]] = value
            yield '.'.join(map(str, path)) + f' = {value!r}', edited


def resumes_or_is_refused(path, evaluator, where):
    """A checkpoint is either refused with one line, or runs a further iteration and
    makes a sound result record."""
    from throw_learner.record import result_record

    try:
        algo, _meta = checkpoint.load(path.parent)
    except CheckpointError as exc:
        assert '\n' not in str(exc), where
        return 'refused'
    try:
        algo.max_iterations = len(algo.history) + 1
        run(algo, evaluator)
        record = result_record(algo, backend='test', model=None, wall_time=0.0,
                               final_policy_return=0.0)
        assert isinstance(record['evaluations'], int)
        json.dumps(record)
    except Exception as exc:
        raise AssertionError(f'{where} was accepted and then failed: {exc!r}') from exc
    return 'resumed'


@pytest.mark.parametrize('name', sorted(ALGORITHMS))
def test_every_edit_of_every_member_and_setting_is_refused_or_harmless(tmp_path, name):
    evaluator = BatchEvaluator(ThrowConfig())
    algo = make_algorithm(name, dim=10, num_samples=6, seed=1, tolerance=0.0, **own(name))
    run(algo, evaluator, should_stop=lambda: len(algo.history) >= 3)
    path = checkpoint.save(tmp_path, algo, {'model': {'kp': 1.0}, 'resumed_at': [2],
                                            'bags': ['b'], 'wall_time_s': 1.5})
    original = path.read_bytes()
    with np.load(path) as npz:
        members = {k: npz[k] for k in npz.files}
    meta = checkpoint.read_meta(tmp_path)
    outcomes = {}
    for key, value in members.items():
        if key == 'meta':
            continue
        for edit in arrays_like(value):
            path.write_bytes(original)
            rewrite(path, **{key: edit})
            where = f'{key} <- {edit.dtype}{edit.shape}'
            outcomes[where] = resumes_or_is_refused(path, evaluator, where)
    for where, edited in edited_meta(meta):
        path.write_bytes(original)
        rewrite(path, meta=meta_bytes(edited))
        outcomes[where] = resumes_or_is_refused(path, evaluator, where)
    refused = [k for k, v in outcomes.items() if v == 'refused']
    # the edits that gave tracebacks before the schema are refused (every other edit
    # above was refused or ran)
    for must in ('a:mean <- <U1(10,)', 'a:cov <- <U1(100,)', 'run.wall_time_s = None',
                 "run.wall_time_s = 'abc'", "values.evaluations = 'abc'",
                 'values.rng.state.inc = -1', 'params.num_samples = 1e+308',
                 'params.dim = 1180591620717411303424'):
        assert must in refused, must
    assert len(outcomes) > 100
