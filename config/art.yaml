# Runtimes to a target (COCO's aRT and ECDF): every learner and three pycma baselines, through
# the same in-process evaluator, from θ0 = 0, for the same budget.
# throw_experiments config/art.yaml (make experiments runs it)
#   ->  results/experiments/art/{summary.md, summary.csv, ecdf.png, traces.json}
#
# Reported on seeds 0-14. Every hyperparameter of dmore and gn was picked on seeds 100-114
# (set seed: 100 to see them); nothing here was tuned on seeds 0-14.
name: art
trials: 15
seed: 0
budget: 2500
r_star: -1.5979644    # the default model's optimum (issue 11)
targets: [10, 1, 0.1, 0.01, 0.001]

configurations:
  gn:       {label: "gn (Gauss-Newton on the landing point, gray-box, defaults)", algorithm: gn}
  dmore:    {label: "dmore (decoupled MORE, defaults)", algorithm: dmore}
  more:     {label: "MORE (defaults)", algorithm: more}
  lq_cma:   {label: "lq-CMA-ES (cma.fmin_lq_surr2, σ0 = 100)", algorithm: lq_cma, params: {sigma: 100.0}}
  pycma:    {label: "pycma CMA-ES, default population, σ0 = 100", algorithm: pycma, params: {sigma: 100.0}}
  uh_cma:   {label: "UH-CMA-ES (pycma with cma.NoiseHandler, σ0 = 100)", algorithm: uh_cma, params: {sigma: 100.0}}
  cmaes:    {label: "cmaes (population 25, σ0 = 100)", algorithm: cmaes, params: {sigma: 100.0}}
  pg_sigma: {label: "pg_sigma (α = 0.4)", algorithm: pg_sigma, params: {alpha: 0.4}}
  npg:      {label: "natural PG (KL step 0.5, σ0 = 100)", algorithm: npg, params: {kl: 0.5, sigma: 100.0}}
  pg:       {label: "PG, baseline, α = 0.4", algorithm: pg, params: {alpha: 0.4, baseline: mean}}
  reps:     {label: "REPS (ε = 0.5)", algorithm: reps, params: {epsilon: 0.5}}
  em:       {label: "EM, λ = 7", algorithm: em, params: {lam: 7.0}}
