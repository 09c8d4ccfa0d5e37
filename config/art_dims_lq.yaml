# lq-CMA-ES on the throw at ℝ³⁰ (15 basis functions a joint), as config/art_dims.yaml runs
# every other learner there: its surrogate refits a quadratic of 496 terms at every one
# of its sequential evaluations, so one trial takes minutes (499 s on one core of an AMD
# EPYC, 2026-12-23), and art_dims leaves it out of ℝ³⁰ to keep that run short. At ℝ⁷⁰ its
# quadratic has 2556 terms and no run here is practical.
# throw_experiments config/art_dims_lq.yaml   ->  results/experiments/art_dims_lq/
name: art_dims_lq
trials: 15
seed: 0
quality: policy
budget: 7500
targets: [100, 10, 1, 0.1, 0.01]

sizes:
  d30: {basis: 15, budget: 7500, r_star: -0.3632724983}

configurations:
  lq_cma:   {label: "lq-CMA-ES (cma.fmin_lq_surr2, σ0 = 100)", algorithm: lq_cma, params: {sigma: 100.0}}
