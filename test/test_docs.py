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


def test_the_docs_state_facts_not_history():
    """A figure carries its date and machine; no page narrates what changed."""
    said = [f'{page.name}: {phrase!r}' for page in PAGES
            for phrase in ('as before', 'last session', 'this session', 'previously')
            if phrase in page.read_text().lower()]
    assert said == []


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
    MORE's iterations within the range it states (the spread over CPUs' floating point:
    throw_experiments.spread) and their returns to the digits shown."""
    from throw_experiments.spread import demo_run

    (stable,) = readme_number(r'EM\'s return agrees to (−[\d.]+) on every CPU')
    digits = len(stable.split('.')[1])
    assert f'{demo_run("em")[0].history[-1].mean_return:.{digits}f}' == stable.replace('−', '-')
    low, high, shown = readme_number(r'algorithm:=gn"\s+# converged after (\d+)–(\d+) '
                                     r'iterations: (-[\d.]+)')
    gn = demo_run('gn')[0]
    assert gn.converged and int(low) <= len(gn.history) <= int(high), len(gn.history)
    assert f'{gn.history[-1].mean_return:.{len(shown) - 3}f}' == shown
    its, shown = readme_number(r'algorithm:=more"\s+# converged after (\d+) iterations: (-[\d.]+)')
    more = demo_run('more')[0]
    assert more.converged and len(more.history) == int(its)
    assert f'{more.history[-1].mean_return:.{len(shown) - 3}f}' == shown


def test_the_readmes_grid_medians_and_art_hold_here_to_what_it_claims():
    """MORE's and EM's medians over the grid's seeds 0-9 (config/hw4.yaml's settings) to
    the digits shown, and gn's and lq-CMA-ES's aRT to Δ ≤ 0.01 over seeds 0-14 within
    the stated ranges (the spread over CPUs' floating point)."""
    from throw_experiments.spread import art_to, grid_median

    more, em = readme_number(r'MORE reaches (−[\d.]+) \(median over 10 seeds\) where\s+EM stays '
                             r'at (−\d+)')
    for key, shown in (('more', more), ('em_l7', em)):
        digits = len(shown.split('.')[1]) if '.' in shown else 0
        assert f'{grid_median(key):.{digits}f}' == shown.replace('−', '-'), key
    low, high, of = readme_number(r'`gn` reaches Δ ≤ 0.01 in (\d+)–(\d+) rollouts\s+\(aRT, '
                                  r'(\d+) of 15 trials')
    art = art_to('gn', {})
    assert art.successes == int(of) and int(low) <= art.art_evaluations <= int(high), art
    low, high = readme_number(r'lq-CMA-ES in (\d+)–(\d+)')
    art = art_to('lq_cma', {'sigma': 100.0})
    assert int(low) <= art.art_evaluations <= int(high), art


def test_the_readmes_landing_under_noise_holds_here():
    """`gn` at 1 cm of landing noise (config/art_noise.yaml's robot, 15 trials): the
    trials whose last recommendation lands within 1 cm, noise-free, in the range the
    README states."""
    from throw_experiments.spread import noisy_gn_misses

    low, high, of = readme_number(r'`gn` lands within 1 cm in (\d+)–(\d+) of (\d+) trials')
    misses = noisy_gn_misses()
    assert len(misses) == int(of) and int(low) <= sum(m <= 0.01 for m in misses) <= int(high), \
        misses
