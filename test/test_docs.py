"""The README and docs/: every link and picture they name exists, the README stays the
first five minutes, and the numbers it leads with are the code's."""
import re
import subprocess

from support import ROOT
from throw_sim.model import OPTIMUM

PAGES = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]


def links(page):
    text = page.read_text()
    for target in re.findall(r'\]\(([^)#\s]+)[^)]*\)', text) + re.findall(r'src="([^"]+)"', text):
        if not target.startswith(('http://', 'https://', 'mailto:')):
            yield target


def test_every_relative_link_and_picture_exists():
    missing = [f'{page.name}: {target}' for page in PAGES for target in links(page)
               if not (page.parent / target).exists()]
    assert missing == []


def test_the_readme_is_short_shows_committed_pictures_and_the_codes_optimum():
    text = (ROOT / 'README.md').read_text()
    assert len(text.splitlines()) <= 250
    pictures = re.findall(r'src="([^"]+)"', text)
    tracked = subprocess.run(['git', 'ls-files', *pictures], cwd=ROOT, capture_output=True,
                             text=True).stdout.split()
    assert pictures and sorted(tracked) == sorted(pictures)
    assert f'−{-OPTIMUM:.7f}' in text and 'make demo' in text and 'make test' in text


def test_every_test_and_throw_check_rule_the_contract_names_exists():
    """docs/contract.md states each rule with the test that checks it: each named test
    file and function exists, and each rule it names in italics is one throw_check
    judges (and each mode of the broken test server is a rule's)."""
    import ast

    text = (ROOT / 'docs' / 'contract.md').read_text()
    named = re.findall(r'`(test/[\w/]+\.py)(?:::(\w+))?`', text)
    assert len(named) >= 15
    for path, name in named:
        tree = ast.parse((ROOT / path).read_text())
        functions = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
        assert not name or name in functions, f'{path}::{name}'
    check = (ROOT / 'throw_contract' / 'check.py').read_text()
    rules = re.findall(r'(?<!\*)\*([^*]+)\*(?!\*)', text)
    assert len(rules) >= 10
    for rule in rules:
        assert rule.strip(' …') in check, rule
    from contract_server import BROKEN

    modes = set(re.findall(r"`([a-z-]+)`", text))
    assert set(BROKEN) <= modes, set(BROKEN) - modes


def readme_number(pattern: str):
    # the README's line breaks fall where its prose does: match it as one line
    found = re.search(pattern, ' '.join((ROOT / 'README.md').read_text().split()))
    assert found, pattern
    return found.groups()


def test_the_readmes_demo_figures_hold_here_to_what_it_claims():
    """The demo's figures, run in-process (the same runs over ROS, as other tests show),
    against the README: EM's return to its digits that hold on every CPU, gn's and
    MORE's iterations within the range it states and their returns to the digits shown."""
    from throw_learner.algorithms import make_algorithm, run
    from throw_sim.model import BatchEvaluator

    def demo(name):
        algo = make_algorithm(name, dim=10, seed=0)
        run(algo, BatchEvaluator())
        return algo

    (stable,) = readme_number(r'EM\'s return agrees to (−[\d.]+) on every CPU')
    digits = len(stable.split('.')[1])
    assert f'{demo("em").history[-1].mean_return:.{digits}f}' == stable.replace('−', '-')
    low, high, shown = readme_number(r'algorithm:=gn"\s+# converged after (\d+)–(\d+) '
                                     r'iterations: (-[\d.]+)')
    gn = demo('gn')
    assert gn.converged and int(low) <= len(gn.history) <= int(high), len(gn.history)
    assert f'{gn.history[-1].mean_return:.{len(shown) - 3}f}' == shown
    its, shown = readme_number(r'algorithm:=more"\s+# converged after (\d+) iterations: (-[\d.]+)')
    more = demo('more')
    assert more.converged and len(more.history) == int(its)
    assert f'{more.history[-1].mean_return:.{len(shown) - 3}f}' == shown


def test_the_readmes_grid_medians_and_gn_art_hold_here_to_what_it_claims():
    """MORE's and EM's medians over the grid's seeds 0-9 (config/hw4.yaml's settings) to
    the digits shown, and gn's aRT to Δ ≤ 0.01 over seeds 0-14 within the stated range."""
    import numpy as np

    from throw_experiments.art import average_runtime
    from throw_experiments.benchmark import Entry
    from throw_experiments.trials import trial
    from throw_experiments.grid_config import load_grid

    more, em = readme_number(r'MORE reaches (−[\d.]+) \(median over 10 seeds\) where\s+EM stays '
                             r'at (−\d+)')
    grid = load_grid(ROOT / 'config' / 'hw4.yaml')
    from throw_learner.algorithms import run
    from throw_sim.model import BatchEvaluator

    for key, shown in (('more', more), ('em_l7', em)):
        finals = []
        for seed in range(10):
            algo = grid.build(grid.configurations[key], seed)
            run(algo, BatchEvaluator())
            finals.append(algo.history[-1].mean_return)
        digits = len(shown.split('.')[1]) if '.' in shown else 0
        assert f'{np.median(finals):.{digits}f}' == shown.replace('−', '-'), (key, finals)
    low, high = readme_number(r'`gn` reaches Δ ≤ 0.01 in (\d+)–(\d+) rollouts')
    art = average_runtime([trial(Entry('gn', 'gn', 'gn', {}, 25), seed, 2500, threads=1)
                           for seed in range(15)], 0.01)
    assert art.successes == 15 and int(low) <= art.art_evaluations <= int(high), art


def test_the_readmes_landing_under_noise_holds_here():
    """`gn` at 1 cm of landing noise (config/art_noise.yaml's robot, 15 trials): the
    trials whose last recommendation lands within 1 cm, noise-free, at least as the
    README says."""
    from throw_experiments.benchmark import load_art, run_all

    shown, of = readme_number(r'`gn` lands within 1 cm in (\d+) of (\d+) trials')
    config = load_art(ROOT / 'config' / 'art_noise.yaml')
    config = config.__class__(**{**config.__dict__, 'trials': int(of),
                                 'entries': tuple(e for e in config.entries if e.key == 'gn'),
                                 'robots': tuple(r for r in config.robots
                                                 if r[0] == 'landing_1cm')})
    traces = run_all(config, jobs=2)['landing_1cm/gn']
    assert sum(t.miss <= 0.01 for t in traces) >= int(shown), [t.miss for t in traces]
