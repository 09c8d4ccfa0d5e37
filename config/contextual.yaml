# One policy for every target: contextual learners trained over the 1 m x 1 m region around
# the default target, scored after each iteration on 25 held-out targets (the centres of a
# 5 x 5 grid of cells: on none of cgn's anchors, 4 or 6 a side), against one single-target learner per
# held-out target, all of whose rollouts count.
# throw_experiments config/contextual.yaml (make experiments-contextual runs it)
#   ->  results/experiments/contextual/{summary.md, summary.csv, learning_curve.png, curves.json}
#
# Reported on seeds 0-14; cgn's settings were picked on seeds 0 and 1 of an in-process
# script before this config existed (docs/theory.md 9b), nothing else was tuned.
name: contextual
trials: 15
seed: 0
budget: 2500
baseline_budget: 1000   # per held-out target: 25 000 in all
region: [1.5, 0.5, 2.5, 1.5]
held_out: 5
errors: [0.05, 0.01, 0.002]
baselines: [gn, lq_cma]

configurations:
  cgn:       {label: "cgn (quadratic features, 4 x 4 anchors of 3 rows)", algorithm: cgn}
  cgn_cubic: {label: "cgn (cubic features, 6 x 6 anchors of 3 rows)", algorithm: cgn, params: {features: cubic, anchors: 6}}
  ccmaes:    {label: "ccmaes (quadratic features, N = 40, σ0 = 100)", algorithm: ccmaes, num_samples: 40}
  creps:     {label: "creps (quadratic features, N = 100)", algorithm: creps, num_samples: 100}
