"""Pictures of a throw: the homework's 5-panel figure, and the arm drawn at one step."""
from __future__ import annotations

import numpy as np

from msg_utils.plots import pyplot

# The homework's panels, as 1-based step numbers.
PANEL_STEPS = (1, 25, 50, 75, 100)


def panel_steps(steps: int) -> list[int]:
    """0-based indices of the panels, scaled to the rollout's length."""
    return [round((s - 1) * (steps - 1) / (PANEL_STEPS[-1] - 1)) for s in PANEL_STEPS]


def release_index(hand: np.ndarray, ball: np.ndarray) -> int | None:
    """The last step at which the ball is at the hand, before it flies (None: it never
    leaves)."""
    away = np.flatnonzero(np.linalg.norm(np.asarray(ball) - np.asarray(hand), axis=1) > 1e-9)
    return int(away[0]) - 1 if away.size and away[0] > 0 else None


def draw_arm(ax, elbow, hand, ball, target, title=''):
    """Draw the arm, the ball and the target; returns their three line artists."""
    arm, = ax.plot([0.0, elbow[0], hand[0]], [0.0, elbow[1], hand[1]], '-o', color='tab:blue',
                   lw=3, ms=5, label='arm')
    dot, = ax.plot(ball[0], ball[1], 'o', color='tab:red', ms=9, label='ball')
    mark, = ax.plot(target[0], target[1], 'x', color='k', ms=12, mew=3, label='target')
    ax.set_xlim(-2.5, 3.0)
    ax.set_ylim(-3.5, 2.5)
    ax.set_aspect('equal')
    ax.grid(alpha=0.3)
    ax.set_title(title)
    return arm, dot, mark


def five_panel_figure(elbow: np.ndarray, hand: np.ndarray, ball: np.ndarray, target,
                      path, suptitle: str = '') -> None:
    """Write the 5-panel PNG of one throw from per-step elbow, hand and ball positions:
    the arm and the ball at five steps, the ball's path so far, and where it left the hand."""
    plt = pyplot()
    ball = np.asarray(ball)
    released = release_index(hand, ball)
    fig, axes = plt.subplots(1, len(PANEL_STEPS), figsize=(16, 4.4), sharey=True)
    for ax, label, k in zip(axes, PANEL_STEPS, panel_steps(len(ball))):
        draw_arm(ax, elbow[k], hand[k], ball[k], target, f'step {label}')
        ax.plot(ball[:k + 1, 0], ball[:k + 1, 1], ':', color='tab:red', lw=1, label='ball path')
        if released is not None and k >= released:
            ax.plot(*ball[released], 'o', mfc='none', mec='tab:red', ms=8,
                    label=f'left the hand (the state of step {released})')
        ax.set_xlabel('x (m)')
    axes[0].set_ylabel('y (m)')
    handles, names = axes[-1].get_legend_handles_labels()
    fig.legend(handles, names, loc='lower center', ncol=len(names), fontsize=8, frameon=False)
    if suptitle:
        fig.suptitle(suptitle)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    try:
        fig.savefig(path, dpi=90, format='png')
    finally:
        plt.close(fig)


def targets_figure(throws, path, suptitle: str = '') -> None:
    """One picture of throws at several targets: each (ball path, target) pair's ball
    path, its landing and its target in a colour of its own, with how far it missed."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 6))
    colours = plt.rcParams['axes.prop_cycle'].by_key()['color']
    for i, (ball, target) in enumerate(throws):
        ball, colour = np.asarray(ball), colours[i % len(colours)]
        miss = float(np.linalg.norm(ball[-1] - np.asarray(target)))
        ax.plot(ball[:, 0], ball[:, 1], '-', color=colour, lw=1)
        ax.plot(*ball[-1], 'o', color=colour, ms=5)
        ax.plot(*target, 'x', color=colour, ms=10, mew=2,
                label=f'({target[0]:.2f}, {target[1]:.2f}): {1000 * miss:.1f} mm off')
    ax.set(xlabel='x (m)', ylabel='y (m)', aspect='equal', title=suptitle)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, title='target: landing error', title_fontsize=8)
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=90, format='png')
    finally:
        plt.close(fig)
