"""What other nodes and tools may know of the learner: its names and its parameter
table (one home: launch files, the demo, the docs and the tests read them here).

The run settings and hyperparameters take their defaults from the algorithms'
constructors, and the description of a hyperparameter whose 0 stands for each
algorithm's own default lists those defaults from the algorithms' DEFAULT_<NAME>
constants: nothing here retypes a default.
"""
from __future__ import annotations

from msg_utils import qos
from msg_utils.names import NodeNames, Topic
from msg_utils.params import ParamSpec
from throw_learner.algorithms.contextual import FEATURES
from throw_learner.algorithms import (ALGORITHMS, BUILT_IN, COMMON, MAX_DIM, MAX_SEED, PLUGINS,
                                      REFUSED, LandingGaussNewton, PolicyGradient,
                                      constructor_default, hyperparameters, make_algorithm, owners)
from throw_contract.names import EVALUATE, SIMULATOR

NODE = 'throw_learner'
PROGRESS = Topic('~/progress', 'ball_throw_interfaces/msg/LearningProgress', qos.PROGRESS)
# The action served with serve:=true (so /throw_learner/learn).
LEARN = '~/learn'
LEARN_TYPE = 'ball_throw_interfaces/action/Learn'
# A goal with this algorithm is a client's probe (Learn.action): it ends at once,
# ABORTED with status rejected, and the server logs it only at debug level.
PROBE_ALGORITHM = ''
NAMES = NodeNames(NODE, (PROGRESS,))
# The node that makes a served goal's evaluate calls, beside the learner: its own
# single-threaded executor keeps the calls as fast as in the one-shot mode while
# the learner's own executor serves the action.
ROLLOUT_CLIENT = f'{NODE}_rollouts'
DEFAULT_ALGORITHM = 'em'
# The service a learner uses by default: the shipped simulator's, in the root namespace.
SIMULATOR_SERVICE = NodeNames(SIMULATOR, (), (EVALUATE,)).resolved_service(EVALUATE)


def _common(name: str, description: str, low, high) -> ParamSpec:
    """A setting every algorithm takes, with the default they share."""
    return ParamSpec(name, constructor_default(DEFAULT_ALGORITHM, name), description, low, high)


def _hyper(name: str, description: str, low=None, high=None, choices=()) -> ParamSpec:
    """A hyperparameter's node parameter: the default that every algorithm taking it
    has in its constructor, and a description naming those algorithms and, where 0
    stands for each one's own default, what it stands for."""
    takers = owners(name)
    shared = {repr(constructor_default(a, name)) for a in takers}
    if len(shared) != 1:
        raise AssertionError(f'{name} has defaults {shared} in {takers}: make it 0 in every '
                             'constructor and give each algorithm a DEFAULT_' + name.upper())
    default = constructor_default(takers[0], name)
    text = f'{", ".join(takers)}: {description}'
    stands_for = {a: ALGORITHMS[a].default_of(name) for a in takers}
    if default == 0 and None not in stands_for.values():
        text += ' 0 picks the algorithm\'s default (' + ', '.join(
            f'{a} {value:g}' for a, value in stands_for.items()) + ').'
    return ParamSpec(name, default, text, low, high, choices)


# Settings every algorithm shares (algorithms.COMMON, less dim, which is the model's).
RUN_PARAMS = (
    ParamSpec('algorithm', DEFAULT_ALGORITHM, 'Policy-search algorithm (a plugin learner '
              'installed by another package included).', choices=tuple(sorted(ALGORITHMS)),
              refused=tuple(sorted(REFUSED.items()))),
    _common('num_samples', 'Rollouts N per iteration.', 2, 100_000),
    _common('max_iterations', 'Iteration budget.', 1, 1_000_000),
    _common('tolerance', 'Stop when |R̄_k - R̄_(k-1)| falls below this (0: never).', 0.0, 1e12),
    _common('seed', 'Seed of the sampling generator; the same seed gives the same run.',
            0, MAX_SEED),
    ParamSpec('noise', 'auto', 'Whether the returns are noisy: then the stop rule asks that '
              'the change of R̄ be below tolerance with 95% confidence, and the learners that '
              'can (gn) are robust to it. auto: on where the simulators declare noise or '
              'failures.', choices=('auto', 'on', 'off'), bool_words=('off', 'on')),
    _common('reevaluate', 'Rollouts per sample (each of its own seed), their returns and '
            'landings averaged; each counts as an evaluation.', 1, 1000),
)
# What `noise` makes of an algorithm's noisy setting (auto: the servers' model says).
NOISE = {'on': True, 'off': False}

# The algorithms' own hyperparameters, spelt as their constructors spell them; each
# is passed to the algorithms that take it.
HYPERPARAMS = (
    _hyper('lam', 'the temperature scale λ, beta = lam / (max R - min R).', 1e-9, 1e6),
    _hyper('reg', 'the regulariser added to the covariance (the spec\'s +I).', 0.0, 1e12),
    _hyper('alpha', 'learning rate of the mean.', 0.0, 1e6),
    _hyper('baseline', 'reward baseline b.', choices=PolicyGradient.BASELINES),
    _hyper('sigma', 'initial (fixed for pg) standard deviation per parameter.', 0.0, 1e150),
    _hyper('alpha_sigma', 'step size of log sigma.', 1e-12, 1e6),
    _hyper('sigma_min', 'lower bound on sigma.', 1e-12, 1e9),
    _hyper('kl', 'KL size of each natural-gradient step.', 1e-12, 1e6),
    _hyper('epsilon', 'KL bound of each update.', 1e-12, 1e6),
    _hyper('epsilon_mean', 'KL bound of the mean\'s step.', 1e-12, 1e6),
    _hyper('epsilon_cov', 'KL bound of the covariance\'s step.', 1e-12, 1e6),
    _hyper('entropy_loss', 'largest entropy decrease per update (nats).', 1e-12, 1e6),
    _hyper('pool', 'iterations of samples the quadratic model is fitted to (gn: the '
           'landing model); dmore\'s default grows with the parameters, to hold 7 samples '
           'a parameter (9 at 30 parameters, 20 at 70, in batches of 25).', 0, 1000),
    _hyper('fit_width', 'radius of the model fit\'s sample weights, in units of sqrt(dim) '
           'standard deviations of the search distribution.', 1e-6, 1e6),
    _hyper('ridge', 'ridge penalty of the quadratic fit.', 0.0, 1e6),
    _hyper('blocks', 'the equal, contiguous blocks of theta (a joint\'s weights each) whose '
           'efforts add: the reward model is a quadratic of each block\'s own weights, '
           'with no products across them (0: one quadratic of all of theta up to 10 '
           f'parameters, {LandingGaussNewton.AUTO_BLOCKS} blocks, the arm\'s joints, above; 1 '
           'on an arm whose joints are coupled).', 0, MAX_DIM),
    ParamSpec('region', [], f'{", ".join(owners("region"))}: the box of contexts (targets) the '
              'policy serves, [x lo, y lo, x hi, y hi] (empty: the simulators\' '
              'context_region).', any_list=True),
    _hyper('features', 'the features phi(c) of the policy\'s mean W phi(c): the monomials '
           'of the context up to this degree.', choices=tuple(FEATURES)),
    _hyper('value_features', 'the features of the baseline V(c) the returns are compared '
           'with (of at least twice the degree of features).', choices=tuple(FEATURES)),
    _hyper('anchors', 'anchor targets per side of the region, a batch\'s contexts '
           '(num_samples rows at each).', 2, 100),
)

def setting_name(algorithm: str, hyperparameter: str) -> str:
    """The node parameter of an algorithm's hyperparameter: <algorithm>.<name>, a built-in
    learner's as a plugin's."""
    return f'{algorithm}.{hyperparameter}'


def _own(name: str, flat: ParamSpec) -> ParamSpec:
    """A built-in learner's own node parameter of a hyperparameter: <name>.<hyperparameter>,
    its constructor's default, the shared table's bounds and meaning."""
    default = constructor_default(name, flat.name)
    default = list(default) if isinstance(default, tuple) else default  # a list parameter
    text = flat.description.split(': ', 1)[1]  # the shared table names its takers first
    stands_for = ALGORITHMS[name].default_of(flat.name)
    if default == 0 and stands_for is not None:
        text = text.split(' 0 picks')[0] + f' 0 picks its default, {stands_for:g}.'
    text = text.strip()
    return ParamSpec(setting_name(name, flat.name), default, text[0].upper() + text[1:],
                     flat.low, flat.high, flat.choices, any_list=flat.any_list)


# Each built-in learner's hyperparameters under its name (gn.pool, more.epsilon).
LEARNER_PARAMS = tuple(_own(name, flat) for name in BUILT_IN for flat in HYPERPARAMS
                       if flat.name in hyperparameters(name))


def _flat(spec: ParamSpec) -> ParamSpec:
    """The shared, flat spelling of a hyperparameter, taken for one release with a notice
    (with_flat_names)."""
    owned = ', '.join(setting_name(a, spec.name) for a in owners(spec.name))
    return ParamSpec(spec.name, spec.default, f'The flat spelling of {owned}: taken for one '
                     'more release, with a notice naming the learner\'s own.', spec.low,
                     spec.high, spec.choices, any_list=spec.any_list)


FLAT_PARAMS = tuple(_flat(spec) for spec in HYPERPARAMS)


def with_flat_names(values: dict, given) -> tuple[dict, list[str]]:
    """values with each flat hyperparameter among `given` (the names set: -p, a goal's
    fields) moved to the run's learner's own name, and the notices that say so."""
    name, out, notices = values['algorithm'], dict(values), []
    takes = hyperparameters(name) if name in ALGORITHMS else ()
    for flat in sorted({spec.name for spec in FLAT_PARAMS} & set(given)):
        own = setting_name(name, flat)
        if flat not in takes:
            notices.append(f'{flat} is not a setting of {name}: not used (its own are '
                           f'{", ".join(setting_name(name, h) for h in takes) or "none"})')
        elif own in given:
            notices.append(f'{flat} and {own} both set: {own} is used (the flat name is taken '
                           'for one more release)')
        else:
            out[own] = values[flat]
            notices.append(f'{flat} is spelt {own} now (the flat name is taken for one more '
                           'release)')
    return out, notices


def _plugin(name: str, hyperparameter: str) -> ParamSpec:
    cls = PLUGINS[name]
    said = cls.DESCRIPTIONS.get(hyperparameter, 'a hyperparameter of its own.')
    return ParamSpec(setting_name(name, hyperparameter), constructor_default(name, hyperparameter),
                     f'{name} (a plugin learner, {cls.__module__}.{cls.__qualname__}): {said}')


# The hyperparameters of the plugin learners installed (algorithms/plugins.py).
PLUGIN_PARAMS = tuple(_plugin(name, h) for name in sorted(PLUGINS) for h in hyperparameters(name))

NODE_PARAMS = (
    ParamSpec('output_dir', 'results', 'Folder under which the run folder is written.',
              nonempty=True),
    ParamSpec('run_name', '', 'Name of the run folder, a plain folder name '
              '(empty: <algorithm>_seed<seed>_<time>-<tag>).', plain_name=True),
    ParamSpec('resume', '', 'A run folder under output_dir (a plain folder name) to continue '
              'from its checkpoint, with the settings it was started with; the run '
              'parameters are then not used.', plain_name=True),
    ParamSpec('serve', False, 'Serve the Learn action on ~/learn and stay up between goals, '
              'instead of one run from the parameters; each goal carries its run settings.'),
    ParamSpec('bag', '', 'The bag that records this run, if any (kept in result.json).'),
    ParamSpec('recorder', '', 'Fully qualified node name of the recorder of this run; if set, '
              'the learner waits (up to service_timeout) for it to subscribe to ~/progress, '
              'and stops with exit 1 if it goes away during the run.'),
    ParamSpec('evaluate_services', [SIMULATOR_SERVICE],
              'The EvaluatePolicy services to fan each batch out over (simulators or robots '
              'serving the same model).'),
    ParamSpec('evaluate_service', '', 'One EvaluatePolicy service; if set, used instead of '
              'evaluate_services (the single-simulator spelling).'),
    ParamSpec('discover_simulators', False, 'Also use every EvaluatePolicy service on the graph '
              '(by type), including simulators that appear during the run.'),
    ParamSpec('reconnect_timeout', 10.0, 'Seconds to go on waiting, after call_timeout, for a '
              'simulator to answer (a restarted one) before the run fails.', 0.0, 3600.0),
    ParamSpec('service_timeout', 10.0, 'Seconds to wait for the service to appear.', 0.0, 3600.0),
    ParamSpec('call_timeout', 30.0, 'Seconds to wait for one evaluate call.', 0.01, 3600.0),
    ParamSpec('publish_mean', False, 'Ask the simulator to stream the current mean policy\'s '
              'throw once per iteration (not counted as an evaluation).'),
    ParamSpec('final_evaluations', 0, 'Rollouts of the final policy at the end of a run, each '
              'of its own seed: its return is their mean, with a 95% confidence interval '
              '(0: 1 where the returns are exact, 20 where they are noisy).', 0, 10_000),
)

PARAMS = RUN_PARAMS + LEARNER_PARAMS + PLUGIN_PARAMS + FLAT_PARAMS + NODE_PARAMS

# What a Learn goal's fields carry: the run's settings, spelt and bounded as the
# parameters (its hyperparameter fields are the flat spellings; a learner's own
# hyperparameters come in its `params`).
GOAL_PARAMS = RUN_PARAMS + FLAT_PARAMS + tuple(p for p in NODE_PARAMS if p.name in
                                               ('run_name', 'resume', 'final_evaluations'))
# Every setting of a run, by its node parameter's name.
SETTINGS = {spec.name: spec for spec in GOAL_PARAMS + LEARNER_PARAMS + PLUGIN_PARAMS}


def goal_value(goal, spec: ParamSpec):
    """A Learn goal's field as its parameter's value: an array field as a list."""
    value = getattr(goal, spec.name)
    return [float(v) for v in value] if isinstance(spec.default, list) else value


def services_of(values: dict) -> list[str]:
    """The services a learner evaluates on: evaluate_service alone if set."""
    return [values['evaluate_service']] if values['evaluate_service'] else \
        list(values['evaluate_services'])


def algorithm_from(values: dict, dim: int, noisy: bool = False):
    """The algorithm a full set of learner parameter values asks for (ValueError if bad);
    noisy: whether the servers' returns are, for noise 'auto'."""
    name = values['algorithm']
    common = {k: values[k] for k in COMMON if k not in ('dim', 'noisy')}
    try:
        return make_algorithm(name, dim=dim, noisy=NOISE.get(values['noise'], noisy), **common,
                              **{k: values[setting_name(name, k)] for k in hyperparameters(name)})
    except TypeError as exc:  # a value of a type the learner cannot take
        raise ValueError(f'{name} cannot be built from these settings: {exc}') from None


def with_params(values: dict, text: str) -> dict:
    """`values` with a goal's `params` (a JSON mapping of the algorithm's hyperparameters
    by their constructor names, any learner's) over them; ValueError naming what is
    wrong."""
    import json

    if not text.strip():
        return values
    try:
        given = json.loads(text)
    except ValueError as exc:
        raise ValueError(f'params is not JSON: {exc}') from None
    except RecursionError:
        raise ValueError('params is nested too deep to be a mapping of hyperparameters') from None
    if not isinstance(given, dict):
        raise ValueError(f'params must be a JSON mapping of hyperparameters, got {text!r}')
    name, out = values['algorithm'], dict(values)
    takes = hyperparameters(name)
    unknown = sorted(set(given) - set(takes))
    if unknown:
        raise ValueError(f'params: {name} takes no {", ".join(unknown)} (it takes: '
                         f'{", ".join(takes) or "nothing"})')
    for key, value in given.items():
        spec = SETTINGS[setting_name(name, key)]
        problem = spec.check(value)
        if problem:
            raise ValueError(f'params: {problem}')
        out[spec.name] = float(value) if isinstance(spec.default, float) else value
    return out


# The node that serves a run's learned contextual policy (policy_node.py).
POLICY_NODE = 'throw_policy'
THROW_AT = '~/throw_at'
THROW_AT_TYPE = 'ball_throw_interfaces/srv/ThrowAt'
POLICY_NAMES = NodeNames(POLICY_NODE, (), (THROW_AT,))
POLICY_PARAMS = (
    ParamSpec('output_dir', 'results', 'Folder that holds the run folder.', nonempty=True),
    ParamSpec('run', '', 'The run folder under output_dir (a plain folder name) of a '
              'contextual learner (creps, ccmaes, cgn), whose result.json holds its policy.',
              plain_name=True, nonempty=True),
    ParamSpec('evaluate_service', SIMULATOR_SERVICE, 'The EvaluatePolicy '
              'service a request with throw_on_simulator=true throws on, at its target.'),
    ParamSpec('call_timeout', 10.0, 'Seconds to wait for the simulator to answer a throw.',
              0.01, 3600.0),
)
