"""The docs' pictures: from the example bag, the last iteration's throw as a GIF and the
run's learning curve with the model's best return drawn in; and the same policy thrown
by both engines, side by side.

    python -m throw_system.pictures bags/example docs/images
"""
from __future__ import annotations

import sys
from pathlib import Path

from throw_bag.reader import Bag, BagError
from throw_bag.replay import animate, progress_rows, throws_of
from throw_learner.figures import learning_curve_figure
from throw_sim.model import BEST_POLICY, OPTIMUM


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


def engines_figure(theta, path: Path) -> None:
    """One θ thrown by each engine: the arm at five steps and the ball's path."""
    import numpy as np

    from throw_sim.engines import engine_for
    from throw_sim.model import ENGINES, ThrowConfig
    from msg_utils.plots import pyplot
    from throw_sim.render import arm_chain, draw_arm, panel_steps

    plt = pyplot()
    fig, axes = plt.subplots(1, len(ENGINES), figsize=(9.6, 4.6), sharey=True)
    for ax, name in zip(axes, ENGINES):
        cfg = ThrowConfig(engine=name)
        throw = engine_for(cfg).rollout(np.asarray(theta, dtype=float))
        for shade, k in zip(np.linspace(0.25, 1.0, 5), panel_steps(cfg.steps)):
            arm, dot, _mark = draw_arm(ax, arm_chain(throw)[k], throw.ball[k], cfg.target)
            arm.set_alpha(shade)
            dot.set_alpha(shade)
        ax.plot(throw.ball[:, 0], throw.ball[:, 1], ':', color='tab:red', lw=1)
        miss = np.linalg.norm(np.asarray(cfg.target) - throw.ball[-1])
        ax.set_title(f'{name}: R = {throw.reward:.4g}, miss {100 * miss:.3g} cm', fontsize=10)
        ax.set_xlabel('x (m)')
    axes[0].set_ylabel('y (m)')
    fig.suptitle('the same θ (the homework model\'s best policy) on both engines; '
                 'the arm at steps 1, 25, 50, 75, 100', fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print('usage: python -m throw_system.pictures BAG OUT_DIR', file=sys.stderr)
        return 2
    try:
        made = render(Path(argv[0]), Path(argv[1]))
        engines_figure(BEST_POLICY, Path(argv[1]) / 'engines.png')
        for path in (*made, Path(argv[1]) / 'engines.png'):
            print(f'wrote {path} ({path.stat().st_size // 1024} KB)')
    except BagError as exc:
        print(f'pictures: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
