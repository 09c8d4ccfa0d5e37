"""The README's pictures, rendered from the example bag: the last iteration's throw as a
GIF and the run's learning curve, with the model's best return drawn in.

    python -m throw_system.pictures bags/example docs/images
"""
from __future__ import annotations

import sys
from pathlib import Path

from throw_bag.reader import Bag, BagError
from throw_bag.replay import animate, progress_rows, throws_of
from throw_learner.results import learning_curve_figure
from throw_sim.model import OPTIMUM


def render(bag_path: Path, out: Path) -> list[Path]:
    bag = Bag(bag_path)
    progress = progress_rows(bag)
    throws = throws_of(bag, progress)
    if not throws or not progress:
        raise BagError(f'{bag_path}: no throws or no progress to draw')
    out.mkdir(parents=True, exist_ok=True)
    gif, curve = out / 'throw.gif', out / 'learning_curve.png'
    animate(throws[-1:], gif, stride=3)
    last = progress[-1][1]
    learning_curve_figure([m.mean_return for _t, m in progress], curve,
                          f'{last.algorithm}, seed 0: the example bag ({len(progress)} iterations)',
                          OPTIMUM)
    return [gif, curve]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print('usage: python -m throw_system.pictures BAG OUT_DIR', file=sys.stderr)
        return 2
    try:
        for path in render(Path(argv[0]), Path(argv[1])):
            print(f'wrote {path} ({path.stat().st_size // 1024} KB)')
    except BagError as exc:
        print(f'pictures: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
