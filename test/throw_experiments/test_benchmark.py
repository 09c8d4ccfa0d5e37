"""Benchmark configs (throw_experiments/benchmark.py): a small benchmark and bad configs."""
import numpy as np
import pytest
from support import SMALL_BENCHMARK, write_config


def test_a_small_benchmark_is_deterministic_and_writes_its_tables(tmp_path):
    from throw_experiments.benchmark import load_art, run_all
    from throw_experiments.cli import main

    config = load_art(write_config(tmp_path, SMALL_BENCHMARK))
    once, again = run_all(config, jobs=1), run_all(config, jobs=2)
    assert once == again
    for key, traces in once.items():
        assert len(traces) == 2 and all(t.spent <= 60 for t in traces), key
        assert all(t.spent >= 60 - (10 if key != 'lq' else 0) for t in traces), key
    assert once['lq'][0].evaluations[:3] == (1, 2, 3)  # one evaluation per call
    config = str(write_config(tmp_path, SMALL_BENCHMARK))
    assert main([config, '--out', str(tmp_path / 'out'), '--jobs', '1']) == 0
    table = (tmp_path / 'out' / 'small' / 'summary.md').read_text()
    assert '| dmore |' in table and 'Iterations' in table
    assert (tmp_path / 'out' / 'small' / 'ecdf.png').stat().st_size > 1000
    rows = (tmp_path / 'out' / 'small' / 'summary.csv').read_text().splitlines()
    assert rows[0].startswith('configuration,target,successes') and len(rows) == 1 + 3 * 5


@pytest.mark.parametrize('text, says', [
    (SMALL_BENCHMARK + 'extra: 1\n', 'unknown key(s) extra'),
    (SMALL_BENCHMARK.replace('num_samples: 10', 'num_samples: 10, lam: 3'), 'unknown key(s) lam'),
    (SMALL_BENCHMARK.replace('num_samples: 10', 'num_samples: 10, params: {lam: 3}'),
     'dmore takes no parameter(s) lam'),
    (SMALL_BENCHMARK.replace('{sigma: 100.0}', '{popsize: 4}'), 'pycma takes only sigma'),
    (SMALL_BENCHMARK.replace('budget: 60', 'budget: 1'),
     '`budget` must be an integer in [2, 10000000], got 1'),
    (SMALL_BENCHMARK.replace('name: small', 'name: ../x'), 'plain folder name'),
    (SMALL_BENCHMARK + 'targets: [0]\n', 'targets must be a list of positive regrets'),
    # a baseline's sigma is checked as a learner's is, and it takes no num_samples
    (SMALL_BENCHMARK.replace('{sigma: 100.0}', '{sigma: abc}'), 'sigma must be a number >= 0'),
    (SMALL_BENCHMARK.replace('{sigma: 100.0}', '{sigma: .nan}'), 'sigma must be a number >= 0'),
    (SMALL_BENCHMARK.replace('{sigma: 100.0}', '{sigma: -1.0}'), 'sigma must be a number >= 0'),
    (SMALL_BENCHMARK.replace('{sigma: 100.0}', '{sigma: 1.0e-200}'), 'so that sigma^2 is a normal'),
    (SMALL_BENCHMARK.replace('lq: {algorithm: lq_cma}', 'lq: {algorithm: lq_cma, num_samples: 5}'),
     'lq_cma takes no num_samples'),
])
def test_bad_benchmark_configs_are_refused_by_name(tmp_path, capsys, text, says):
    from throw_experiments.cli import main

    assert main([str(write_config(tmp_path, text)), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count('\n') == 1, err
    assert not (tmp_path / 'out').exists()


def test_a_baselines_sigma_of_0_is_its_default(tmp_path):
    from throw_experiments.benchmark import BASELINE_SIGMA, load_art

    config = load_art(write_config(tmp_path, SMALL_BENCHMARK.replace('{sigma: 100.0}', '{sigma: 0}'),
                                   'art.yaml'))
    pycma = next(e for e in config.entries if e.algorithm == 'pycma')
    lq = next(e for e in config.entries if e.algorithm == 'lq_cma')
    assert pycma.params == lq.params == {'sigma': BASELINE_SIGMA}


def test_a_benchmark_on_the_mujoco_engine_from_a_start_runs_and_reports_its_landings(tmp_path):
    from throw_experiments.benchmark import load_art, run_all, trial, write_report

    start = [10.0] * 10
    text = f'''
name: mj
engine: mujoco
r_star: -2.0
trials: 1
seed: 0
budget: 30
configurations:
  em: {{algorithm: em, num_samples: 10}}
  em_from: {{algorithm: em, num_samples: 10, start: {start}}}
  lq: {{algorithm: lq_cma, start: {start}}}
'''
    config = load_art(write_config(tmp_path, text, 'mj.yaml'))
    assert config.engine == 'mujoco' and config.entries[1].start == tuple(start)
    traces = run_all(config, jobs=1)
    # through the MuJoCo engine: the same trial of em again is the same trace, which
    # the hw4 engine would not give
    again = trial(config.entries[0], config.seed, config.budget, 'mujoco')
    assert again == traces['em'][0]
    assert again.best != trial(config.entries[0], config.seed, config.budget, 'hw4').best
    assert traces['em_from'][0].best != traces['em'][0].best  # the start is where it began
    assert traces['lq'][0].spent == 30 and traces['em'][0].miss is not None
    summary = write_report(config, traces, tmp_path / 'out').read_text()
    assert 'engine mujoco' in summary and 'trials within 1 cm' in summary


@pytest.mark.parametrize('change, says', [
    ('engine: bullet\nr_star: -2.0\n', '`engine` must be one of hw4, mujoco'),
    ('engine: mujoco\n', '`r_star` must be given for engine mujoco'),
])
def test_an_engine_is_one_there_is_and_needs_its_best_return(tmp_path, change, says):
    from throw_experiments.benchmark import load_art
    from throw_experiments.config_file import ConfigError

    with pytest.raises(ConfigError) as err:
        load_art(write_config(tmp_path, SMALL_BENCHMARK + change, 'e.yaml'))
    assert says in str(err.value)


def test_the_ecdf_keeps_its_legend_in_the_picture_and_names_configurations_that_reached_none(
        tmp_path):
    from PIL import Image

    from throw_experiments.art import Runtime
    from throw_experiments.benchmark import ecdf_figure, load_art

    config = load_art(write_config(tmp_path, SMALL_BENCHMARK))
    reached = [Runtime(t, 1, 2, 45.0, 3.0, (30, None)) for t in config.targets]
    never = [Runtime(t, 0, 2, float('inf'), float('inf'), (None, None)) for t in config.targets]
    labels = {'dmore': 'dmore', 'pycma': 'pycma (CMA-ES)', 'lq': 'lq-CMA-ES'}
    shown = ecdf_figure(config, {'dmore': reached, 'pycma': never, 'lq': never}, labels,
                        tmp_path / 'ecdf.png')
    assert shown == ['dmore', 'pycma (CMA-ES): reached no pair', 'lq-CMA-ES: reached no pair']
    import numpy as np

    with Image.open(tmp_path / 'ecdf.png') as image:
        pixels = np.asarray(image.convert('L'))
    # nothing is cut at the picture's edges: the legend beside the plot is inside it
    assert pixels[:, -3:].min() == 255 and pixels[:, :3].min() == 255


ROBOTS = '''
robots:
  noisy: {landing_noise: 0.01, failure_rate: 0.2}
  limited: {torque_limit: 50.0}
'''


def test_a_benchmark_on_robots_runs_every_configuration_on_each_and_measures_noise_free(tmp_path):
    import numpy as np

    from throw_experiments.benchmark import load_art, run_all, write_report
    from throw_experiments.trials import RobotEvaluator, trial
    from throw_sim.engines import engine_for
    from throw_sim.model import ThrowConfig

    config = load_art(write_config(tmp_path, SMALL_BENCHMARK.replace(
        'lq: {algorithm: lq_cma}', 'lq: {algorithm: lq_cma}\n  uh: {algorithm: uh_cma}') + ROBOTS))
    assert [name for name, _s in config.robots] == ['noisy', 'limited']
    traces = run_all(config, jobs=2)
    assert set(traces) == {f'{r}/{k}' for r in ('noisy', 'limited') for k in
                           ('dmore', 'pycma', 'lq', 'uh')}
    assert traces == run_all(config, jobs=1)  # the rows' seeds are the trial's own
    robot = dict(config.robots[0][1])
    for entry in config.entries:
        assert trial(entry, 3, 60, robot=robot) != trial(entry, 3, 60), entry.key
    # the trace's quality is the noise-free return of what the learner recommends
    evaluator = RobotEvaluator('hw4', robot, seed=0)
    theta = np.full(10, 20.0)
    got = evaluator.evaluate(np.repeat(theta[None], 5, 0))
    assert got.failed.any() or not np.allclose(got[0], got[0][0])
    evaluator.recommend(theta)
    clean = engine_for(ThrowConfig()).evaluate(theta[None])
    assert evaluator.trace().best == (float(clean[0][0]),) and evaluator.trace().evaluations == (5,)
    summary = write_report(config, traces, tmp_path / 'out').read_text()
    assert '## noisy: failure_rate 0.2, landing_noise 0.01' in summary
    assert 'the last recommendation landed (noise-free)' in summary
    assert (tmp_path / 'out' / 'ecdf_limited.png').stat().st_size > 1000


@pytest.mark.parametrize('robots, says', [
    ('robots: {a: {landing_noise: -1.0}}\n', 'robots.a: landing_noise must be'),
    ('robots: {a: {gust: 1.0}}\n', 'robots.a: unknown key(s) gust'),
    ('robots: {a: {failure_rate: 2.0}}\n', 'failure_rate must be in [0, 1]'),
    ('robots: {a: {joint_limits: [1.0]}}\n', 'joint_limits must be empty or'),
    ('robots: {"../a": {failure_rate: 0.1}}\n', 'plain folder name'),
    ('robots: []\n', 'robots must be a non-empty mapping'),
    ('robots: {a: 3}\n', 'robots.a must be a mapping'),
    ('sizes: {a: {basis: 8}}\n', 'sizes.a: `r_star` must be given'),
    ('sizes: {a: {basis: 1, r_star: -1.0}}\n', '`basis` must be an integer in [2,'),
    ('sizes: {a: {basis: 5, skip: [nope]}}\n', 'sizes.a.skip must be a list of some'),
    ('sizes: {a: {basis: 5, skip: [dmore, pycma, lq]}}\n', 'not all'),
    ('sizes: {a: {basis: 5, wide: 2}}\n', 'sizes.a: unknown key(s) wide'),
    ('sizes: {"../a": {basis: 5}}\n', 'plain folder name'),
    ('sizes: {}\n', 'sizes must be a non-empty mapping'),
    ('sizes: {a: 3}\n', 'sizes.a must be a mapping'),
])
def test_bad_robots_and_sizes_in_a_benchmark_are_refused_by_name(tmp_path, capsys, robots, says):
    from throw_experiments.cli import main

    assert main([str(write_config(tmp_path, SMALL_BENCHMARK + robots)), '--out',
                 str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count('\n') == 1, err


SIZES = '''sizes:
  small5: {basis: 5}
  small8: {basis: 8, budget: 40, r_star: -0.5, skip: [lq]}
'''


def test_a_benchmark_at_sizes_runs_each_configuration_at_each_throw_with_its_own_budget(tmp_path):
    from throw_experiments.benchmark import load_art, run_all, write_report
    from throw_experiments.trials import trial

    config = load_art(write_config(tmp_path, SMALL_BENCHMARK + SIZES))
    assert [(s.name, s.basis, s.budget, s.r_star) for s in config.sizes] == [
        ('small5', 5, 60, config.r_star), ('small8', 8, 40, -0.5)]
    traces = run_all(config, jobs=2)
    assert set(traces) == {'small5/dmore', 'small5/pycma', 'small5/lq',
                           'small8/dmore', 'small8/pycma'}
    assert all(t.spent <= 40 for t in traces['small8/dmore'])
    # the homework's size is the run without sizes, trial for trial
    plain = load_art(write_config(tmp_path, SMALL_BENCHMARK, 'plain.yaml'))
    assert traces['small5/dmore'] == run_all(plain, jobs=1)['dmore']
    dmore = config.entries[0]
    assert trial(dmore, 3, 40, basis=8) != trial(dmore, 3, 40, basis=5)
    summary = write_report(config, traces, tmp_path / 'out').read_text()
    assert '## small8: 8 basis functions a joint (θ ∈ ℝ^16), budget 40 evaluations, R* = -0.5' \
        in summary
    assert '| lq |' in summary.split('## small8')[0] and '| lq |' not in summary.split('## small8')[1]
    assert (tmp_path / 'out' / 'ecdf_small8.png').stat().st_size > 1000


def test_a_start_at_sizes_has_two_numbers_for_each_basis_function_of_every_size(tmp_path, capsys):
    from throw_experiments.cli import main

    text = SMALL_BENCHMARK.replace('num_samples: 10', f'num_samples: 10, start: {[0.0] * 10}')
    assert main([str(write_config(tmp_path, text + 'sizes: {a: {basis: 5}, b: {basis: 6, '
                                  'r_star: -1.0}}\n')), '--out', str(tmp_path / 'out')]) == 2
    assert 'start has 10 numbers, not two for each basis function' in capsys.readouterr().err


def test_a_benchmark_of_the_policys_quality_measures_each_recommendation_noise_free(tmp_path):
    import numpy as np

    from throw_experiments.benchmark import load_art, run_all, write_report
    from throw_learner.algorithms import make_algorithm, run
    from throw_sim.engines import engine_for
    from throw_sim.model import ThrowConfig

    config = load_art(write_config(tmp_path, SMALL_BENCHMARK + 'quality: policy\n'))
    samples = run_all(load_art(write_config(tmp_path, SMALL_BENCHMARK, 'samples.yaml')))
    traces = run_all(config, jobs=2)
    assert traces.keys() == samples.keys() and traces['dmore'] != samples['dmore']
    # a learner's trace ends at its final policy's landing, as the same run in-process gives
    algo = make_algorithm('dmore', dim=10, seed=3, num_samples=10, max_iterations=6,
                          tolerance=0.0)
    engine = engine_for(ThrowConfig())
    run(algo, engine)
    reward, ball = engine.evaluate(algo.final_policy[None])
    trace = traces['dmore'][0]
    assert trace.evaluations[-1] == 60 and trace.best[-1] >= float(reward[0])
    assert trace.miss == float(np.linalg.norm(ball[0] - np.array([2.0, 1.0])))
    summary = write_report(config, traces, tmp_path / 'out').read_text()
    assert 'the last recommendation landed (noise-free)' in summary


@pytest.mark.parametrize('text', ['quality: best\n', 'quality: samples\nrobots: {a: {}}\n'])
def test_a_quality_is_one_a_benchmark_measures(tmp_path, capsys, text):
    from throw_experiments.cli import main

    assert main([str(write_config(tmp_path, SMALL_BENCHMARK + text)), '--out',
                 str(tmp_path / 'out')]) == 2
    assert 'quality must be samples' in capsys.readouterr().err


ARM_BENCHMARK = '''
name: arm
arm: reacher
trials: 2
seed: 0
budget: 100
configurations:
  cmaes: {algorithm: cmaes, num_samples: 10}
  pycma: {algorithm: pycma, params: {sigma: 100.0}}
'''


def test_a_benchmark_on_another_arm_measures_the_landing_miss_of_each_recommendation(tmp_path):
    from throw_experiments.benchmark import load_art, run_all
    from throw_sim.engines import engine_for
    from throw_sim.interface import robot_config

    config = load_art(write_config(tmp_path, ARM_BENCHMARK))
    assert config.arm == 'reacher' and config.r_star == 0.0 and config.targets == (0.05, 0.01, 0.002)
    traces = run_all(config, jobs=1)
    assert sorted(traces) == ['cmaes', 'pycma'] and all(len(t) == 2 for t in traces.values())
    # a cmaes trial's last recommendation is its final policy, re-thrown here
    from throw_learner.algorithms import make_algorithm, run

    engine = engine_for(robot_config('reacher'))
    algo = make_algorithm('cmaes', dim=10, seed=0, num_samples=10, max_iterations=10,
                          tolerance=0.0)
    run(algo, engine)
    landing = engine.evaluate(algo.final_policy[None]).ball_final[0]
    miss = float(np.linalg.norm(landing - np.array(engine.cfg.target)))
    trace = traces['cmaes'][0]  # the best miss so far after each batch, the last one's miss
    assert trace.miss == miss and trace.best[-1] >= -miss and trace.spent == 100
    assert all(b <= 0 for b in trace.best)


@pytest.mark.parametrize('old, new, says', [
    ('arm: reacher', 'arm: nobody', "robot 'nobody' is neither a packaged robot"),
    ('seed: 0', 'seed: 0\nr_star: -1.0', "an arm's benchmark takes no r_star"),
    ('seed: 0', 'seed: 0\nengine: hw4', "an arm's benchmark takes no engine"),
    ('seed: 0', 'seed: 0\ntargets: [0.0]', 'targets must be a list of landing misses (m)'),
])
def test_bad_arm_benchmarks_are_refused_by_name(tmp_path, capsys, old, new, says):
    from throw_experiments.cli import main

    text = ARM_BENCHMARK.replace(old, new)
    assert main([str(write_config(tmp_path, text)), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count('\n') == 1, err
