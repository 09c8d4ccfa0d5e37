"""A run's figures: its learning curve, and the throw of its final policy where a model
view can draw it (throw_learner.model_view), from the record (the final policy's return
is the one the simulators answered, not a drawing's)."""
from __future__ import annotations

import json

import numpy as np

from msg_utils.plots import pyplot
from throw_learner.model_view import ModelView
from throw_learner.run_folder import CURVE_FILE, RESULT_FILE, THROW_FILE


# The decades either side of 1 that the learning curve's log axis draws: matplotlib's
# log ticks overflow on a span of near 300 (a diverged run's -1e275).
DRAWN = 200


def learning_curve_figure(mean_returns, path, title: str = '',
                          optimum: float | None = None, policy: float | None = None) -> list[str]:
    """-R̄ per iteration on a log axis, with the model's best return where it is known;
    points a log axis cannot place (not finite, or more than DRAWN decades from 1) are
    left out, and a note says how many. Returns the legend's entries."""
    from matplotlib.ticker import MaxNLocator

    r = np.asarray([np.nan if v is None else v for v in mean_returns], dtype=float)
    it = np.arange(1, r.size + 1)
    with np.errstate(invalid='ignore'):
        ok = np.isfinite(r) & (-r > 10.0 ** -DRAWN) & (-r < 10.0 ** DRAWN)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.plot(it[ok], -r[ok], '-o', ms=3, label='−R̄ of each iteration')
    if optimum is not None and optimum < 0:
        ax.axhline(-optimum, color='tab:green', ls='--', lw=1,
                   label=f'the best reachable, −R* = {-optimum:.4g}')
    if policy is not None and 10.0 ** -DRAWN < -policy < 10.0 ** DRAWN:
        ax.plot([r.size], [-policy], '*', ms=11, color='tab:red',
                label=f'the final policy, −R = {-policy:.4g}')
    legend = ax.legend(fontsize=8)
    ax.set_yscale('log')
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel('iteration')
    ax.set_ylabel('−R̄ (average return, negated)')
    ax.grid(alpha=0.3, which='both')
    if not ok.all():
        ax.text(0.02, 0.02, f'{int((~ok).sum())} iteration(s) not finite or beyond '
                f'1e±{DRAWN} (overflow), not drawn',
                transform=ax.transAxes, fontsize=8, color='tab:red')
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=90, format='png')
    finally:
        plt.close(fig)
    return [t.get_text() for t in legend.get_texts()]


def run_files(record: dict, mean_policy, view: ModelView | None = None) -> list:
    """The (name, write(file)) of a run's files, result.json first: its record, the
    learning curve, and the throw of its final policy where the view can draw the
    run's model (its trajectory; its return is the record's)."""
    label = f'{record["algorithm"]} (seed {record["seed"]}), {record["status"]}'
    theta = np.asarray(mean_policy, dtype=float)
    facts = record.get('model')
    # a contextual policy serves a region: one target's best return is not its own
    optimum = view.best_return(facts) if view is not None and facts and \
        not record.get('policy') else None
    strict = json.dumps(record, indent=2, allow_nan=False) + '\n'  # no NaN, no inf
    files = [(RESULT_FILE, lambda f: f.write(strict.encode())),
             (CURVE_FILE, lambda f: learning_curve_figure(
                 record['mean_returns'], f, label, optimum, record.get('final_policy_return')))]
    if view is None or not facts or view.problem(facts, theta.size) or \
            not np.all(np.isfinite(theta)):
        return files
    shown = record.get('final_policy_return')
    said = f'R = {shown:.4g}' if shown is not None else 'R not known'
    # a contextual policy's final policy is its mean at its region's centre
    region = (record.get('policy') or {}).get('region')
    target = tuple(np.mean(np.reshape(region, (2, -1)), axis=0)) if region else \
        view.target(facts)
    title = f'final policy: {said}  ({label})'
    files.append((THROW_FILE, lambda f: view.draw_throw(facts, theta, target, title, f)))
    return files
