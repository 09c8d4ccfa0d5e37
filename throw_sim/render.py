"""Pictures of a throw: the homework's 5-panel figure, and the arm drawn at one step.

An arm is drawn as the chain of points its links join, seen on the x-y plane: the
homework's plane (y up), or the floor of another arm (z up: from above).
"""
from __future__ import annotations

import numpy as np

from msg_utils.plots import pyplot

# The homework's panels, as 1-based step numbers.
PANEL_STEPS = (1, 25, 50, 75, 100)


def panel_steps(steps: int) -> list[int]:
    """0-based indices of the panels, scaled to the rollout's length."""
    return [round((s - 1) * (steps - 1) / (PANEL_STEPS[-1] - 1)) for s in PANEL_STEPS]


# The homework's view: its whole reach, and the default target.
HOMEWORK_VIEW = ((-2.5, 3.0), (-3.5, 2.5))


def arm_chain(rollout) -> np.ndarray:
    """(steps, n, 2 or 3): the points a rollout's arm joins at each step (the homework's:
    shoulder, elbow, hand)."""
    if rollout.chain is not None:
        return rollout.chain
    return np.stack([np.zeros_like(rollout.elbow), rollout.elbow, rollout.hand], axis=1)


def view_of(chain: np.ndarray, ball: np.ndarray, target) -> tuple:
    """The x and y limits a throw is drawn in: the homework's (an arm of three points in
    the z = 0 plane: its shoulder, elbow and hand), or what shows every point of another
    arm (in 3-D), its ball and its target."""
    chain = np.asarray(chain)
    if chain.shape[-2] == 3 and (chain.shape[-1] == 2 or not np.any(chain[..., 2:])):
        return HOMEWORK_VIEW
    points = np.vstack([chain[..., :2].reshape(-1, 2), np.asarray(ball)[:, :2],
                        np.asarray(target, dtype=float)[None, :2]])
    points = points[np.isfinite(points).all(axis=1)]
    low, high = points.min(axis=0), points.max(axis=0)
    margin = 0.1 * max(float(np.max(high - low)), 0.05)
    return tuple((float(lo - margin), float(hi + margin)) for lo, hi in zip(low, high))


def release_index(hand: np.ndarray, ball: np.ndarray) -> int | None:
    """The last step at which the ball is at the hand, before it flies (None: it never
    leaves). The homework's ball is at the hand exactly; another arm's is held there by a
    constraint, within a few millimetres: within a hundredth of the hand's reach."""
    hand, ball = np.asarray(hand), np.asarray(ball)
    gap = np.linalg.norm(ball - hand, axis=1)
    exact = len(gap) > 1 and bool((gap[1:] <= 1e-9).any())
    reach = float(np.ptp(hand, axis=0).max(initial=0.0)) if len(hand) else 0.0
    away = np.flatnonzero(gap > (1e-9 if exact else max(1e-9, 1e-2 * reach)))
    return int(away[0]) - 1 if away.size and away[0] > 0 else None


def draw_arm(ax, points, ball, target, title='', view=HOMEWORK_VIEW):
    """Draw the arm (the chain of its points), the ball and the target in `view`;
    returns their three line artists."""
    points = np.asarray(points)
    arm, = ax.plot(points[:, 0], points[:, 1], '-o', color='tab:blue', lw=3, ms=5, label='arm')
    dot, = ax.plot(ball[0], ball[1], 'o', color='tab:red', ms=9, label='ball')
    mark, = ax.plot(target[0], target[1], 'x', color='k', ms=12, mew=3, label='target')
    ax.set_xlim(*view[0])
    ax.set_ylim(*view[1])
    ax.set_aspect('equal')
    ax.grid(alpha=0.3)
    ax.set_title(title)
    return arm, dot, mark


def five_panel_figure(chain: np.ndarray, ball: np.ndarray, target, path,
                      suptitle: str = '') -> None:
    """Write the 5-panel PNG of one throw from per-step arm points (steps, n, 2 or 3: the
    homework's shoulder, elbow and hand, arm_chain()) and ball positions: the arm and the
    ball at five steps, the ball's path so far, and where it left the hand."""
    plt = pyplot()
    chain, ball = np.asarray(chain), np.asarray(ball)[:, :2]
    released = release_index(chain[:, -1, :2], ball)
    view = view_of(chain, ball, target)
    fig, axes = plt.subplots(1, len(PANEL_STEPS), figsize=(16, 4.4), sharey=True)
    for ax, label, k in zip(axes, PANEL_STEPS, panel_steps(len(ball))):
        draw_arm(ax, chain[k], ball[k], target, f'step {label}', view)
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
