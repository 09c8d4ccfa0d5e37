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
