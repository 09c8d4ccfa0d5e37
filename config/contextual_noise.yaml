# config/contextual.yaml trained on a robot whose landings are seen with 1 cm of noise (the
# learners told the returns are noisy); the policy is scored noise-free, as in the others.
# throw_experiments config/contextual_noise.yaml (make experiments-contextual runs it)
name: contextual_noise
trials: 15
seed: 0
budget: 2500
baseline_budget: 1000
region: [1.5, 0.5, 2.5, 1.5]
held_out: 5
errors: [0.05, 0.01, 0.002]
baselines: [gn]
robot: {landing_noise: 0.01}

configurations:
  cgn:       {label: "cgn (quadratic features, 4 x 4 anchors of 3 rows)", algorithm: cgn}
  cgn_cubic: {label: "cgn (cubic features, 6 x 6 anchors of 3 rows)", algorithm: cgn, params: {features: cubic, anchors: 6}}
