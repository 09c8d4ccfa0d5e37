"""The learner's parameter table (throw_learner/interface.py): one spelling and one
default per setting, the algorithms' own, for the node and for a Learn goal alike."""
import numpy as np
import pytest

from msg_utils.params import defaults
from throw_learner import interface as learner
from throw_learner.algorithms import (ALGORITHMS, COMMON, constructor_default, hyperparameters,
                                      make_algorithm, owners, run)
from throw_sim.model import NUM_PARAMS, BatchEvaluator
from support import own


def test_every_hyperparameter_has_one_spelling_in_node_and_constructors():
    node = {spec.name for spec in learner.HYPERPARAMS}
    taken = {name for algo in ALGORITHMS for name in hyperparameters(algo)}
    assert node == taken
    # noisy is the node's `noise` (auto: as the servers declare)
    assert {spec.name for spec in learner.RUN_PARAMS} - {'algorithm', 'noise'} == \
        set(COMMON) - {'dim', 'noisy'}


@pytest.mark.parametrize('spec', [s for s in learner.RUN_PARAMS[1:] + learner.HYPERPARAMS
                                  if s.name != 'noise'], ids=lambda s: s.name)
def test_every_default_is_the_constructors_of_every_algorithm_that_takes_it(spec):
    for name in owners(spec.name) or ALGORITHMS:
        default = constructor_default(name, spec.name)
        assert (list(default) if isinstance(default, tuple) else default) == spec.default, name


def test_a_shared_name_whose_defaults_differ_is_0_and_the_description_says_what_0_is():
    alpha = next(s for s in learner.HYPERPARAMS if s.name == 'alpha')
    assert alpha.default == 0.0 and alpha.check(0.0) == ''
    assert '(pg 0.1, pg_sigma 0.4)' in alpha.description
    assert make_algorithm('pg', dim=10).alpha == 0.1 and make_algorithm('pg_sigma', dim=10).alpha == 0.4
    sigma = next(s for s in learner.HYPERPARAMS if s.name == 'sigma')
    assert all(f'{a} {ALGORITHMS[a].DEFAULT_SIGMA:g}' in sigma.description for a in ALGORITHMS)


@pytest.mark.parametrize('name', sorted(ALGORITHMS))
def test_the_node_given_only_algorithm_and_seed_runs_what_make_algorithm_runs(name):
    """What the node does with its declared values (all defaults but these two), against
    the factory with nothing but the name and the seed: the same settings, the same run."""
    region = {'region': own(name)['region']} if own(name) else {}  # a contextual one's
    values = {**defaults(learner.PARAMS), 'algorithm': name, 'seed': 3,
              **{learner.setting_name(name, k): v for k, v in region.items()}}
    from_node = learner.algorithm_from(values, NUM_PARAMS)
    from_factory = make_algorithm(name, dim=10, seed=3, **region)
    assert from_node.params() == from_factory.params()
    for algo in (from_node, from_factory):
        algo.max_iterations = 4
        run(algo, BatchEvaluator())
    assert [h.mean_return for h in from_node.history] == \
        [h.mean_return for h in from_factory.history]
    np.testing.assert_array_equal(from_node.mean, from_factory.mean)


def test_the_goal_fields_are_the_parameters_with_their_defaults():
    from ball_throw_interfaces.action import Learn

    goal = Learn.Goal()
    assert sorted(goal.get_fields_and_field_types()) == sorted(
        [p.name for p in learner.GOAL_PARAMS] + ['params'])
    for spec in learner.GOAL_PARAMS:
        assert learner.goal_value(goal, spec) == spec.default, spec.name
        assert spec.check(learner.goal_value(goal, spec)) == '', spec.name
    assert {p.name for p in learner.GOAL_PARAMS} <= {p.name for p in learner.PARAMS}


@pytest.mark.parametrize('params, says', [
    ('{"region": [[1.5, 0.5], [2.5, 1.5]]}', 'region must be a list of numbers'),
    ('{"region": null}', 'region must be a list, got None'),
    ('{"region": [1.5, 0.5, "x", 1.5]}', 'region must be a list of numbers'),
    ('[' * 100_000 + ']' * 100_000, 'params is nested too deep'),
])
def test_a_goals_bad_params_are_a_value_error_naming_them(params, says):
    """What a goal's `params` may hold that no learner takes: refused (the goal then
    ends rejected), not a TypeError or RecursionError of the server."""
    from throw_learner.interface import PARAMS, algorithm_from, with_params

    values = {**{p.name: p.default for p in PARAMS}, 'algorithm': 'cgn'}
    with pytest.raises(ValueError, match=says):
        algorithm_from(with_params(values, params), 10)


def test_each_learners_settings_are_under_its_name_and_the_flat_ones_say_so():
    """gn.pool, em.lam: each built-in learner's own, its constructor's default; a flat
    name set is the run's learner's own for one more release, with a notice."""
    names = {spec.name: spec for spec in learner.PARAMS}
    assert names['gn.pool'].default == 0 and 'its default, 4' in names['gn.pool'].description
    assert names['em.lam'].default == 7.0 and 'em.lam' not in names['em.lam'].description
    assert 'gn.pool' in names['pool'].description and 'more.pool' in names['pool'].description
    values = {**defaults(learner.PARAMS), 'algorithm': 'gn', 'pool': 3, 'lam': 3.0}
    moved, notices = learner.with_flat_names(values, ['pool', 'lam'])
    assert moved['gn.pool'] == 3 and learner.algorithm_from(moved, 10).pool == 3
    assert notices == ['lam is not a setting of gn: not used (its own are gn.pool, gn.sigma, '
                       'gn.blocks)', 'pool is spelt gn.pool now (the flat name is taken for one '
                       'more release)']
    both = learner.with_flat_names({**values, 'gn.pool': 2}, ['pool', 'gn.pool'])
    assert both[0]['gn.pool'] == 2 and 'both set: gn.pool is used' in both[1][0]
