# The throw at more DMP weights: 5, 15 and 35 basis functions a joint (θ ∈ ℝ¹⁰, ℝ³⁰, ℝ⁷⁰),
# every learner and two pycma baselines through the same in-process evaluator, from θ0 = 0,
# for a budget of 250 rollouts a parameter. A trace is the noise-free return of each
# iteration's recommendation (a learner's final policy, a baseline's mean): at 30 and 70
# parameters the best rollout of a still-wide search is far worse than its mean.
# throw_experiments config/art_dims.yaml
#   ->  results/experiments/art_dims/{summary.md, summary.csv, ecdf_d10.png, ..., traces.json}
#
# Each size's R* is throw_experiments.optimum --basis B --seeds 0 (the homework's best
# policy carried over and polished by Newton steps). At ℝ⁷⁰, lq-CMA-ES's surrogate has
# 2556 terms and is refitted at every evaluation; it is left out there. lq-CMA-ES at ℝ³⁰
# is config/art_dims_lq.yaml: its 15 trials there took 72 minutes with two workers
# (2026-12-24, an AMD EPYC, 2 cores).
name: art_dims
trials: 15
seed: 0
quality: policy
budget: 2500
targets: [100, 10, 1, 0.1, 0.01]

sizes:
  d10: {basis: 5}
  d30: {basis: 15, budget: 7500, r_star: -0.3632724983, skip: [lq_cma]}
  d70: {basis: 35, budget: 17500, r_star: -0.3502135876, skip: [lq_cma]}

configurations:
  more:     {label: "MORE (defaults)", algorithm: more}
  dmore:    {label: "dmore (decoupled MORE, defaults)", algorithm: dmore}
  gn:       {label: "gn (Gauss-Newton on the landing point, defaults)", algorithm: gn}
  cmaes:    {label: "cmaes (population 25, σ0 = 100)", algorithm: cmaes, params: {sigma: 100.0}}
  pycma:    {label: "pycma CMA-ES, default population, σ0 = 100", algorithm: pycma, params: {sigma: 100.0}}
  lq_cma:   {label: "lq-CMA-ES (cma.fmin_lq_surr2, σ0 = 100)", algorithm: lq_cma, params: {sigma: 100.0}}
  npg:      {label: "natural PG (KL step 0.5, σ0 = 100)", algorithm: npg, params: {kl: 0.5, sigma: 100.0}}
  reps:     {label: "REPS (ε = 0.5)", algorithm: reps, params: {epsilon: 0.5}}
  em:       {label: "EM, λ = 7", algorithm: em, params: {lam: 7.0}}
