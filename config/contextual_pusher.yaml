# One policy for every target of a floor region on Gymnasium's pusher (throw_sim -p
# robot:=pusher, docs/robots.md): cgn with 25 rows at each of its 4 x 4 anchors (at 3 or
# 10 rows its steps are never taken on this arm: docs/experiments.md), scored on 25
# held-out targets; a budget of 10000 rollouts.
#   throw_experiments config/contextual_pusher.yaml   (make experiments-robots runs it)
name: contextual_pusher
arm: pusher
trials: 15
seed: 0
budget: 10000
region: [0.6, -1.0, 1.1, 0.0]
held_out: 5
errors: [0.05, 0.02, 0.01, 0.002]
baselines: []

configurations:
  cgn: {label: "cgn (quadratic features, 4 x 4 anchors of 25 rows)", algorithm: cgn, num_samples: 25}
