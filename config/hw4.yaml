# The homework-4 grid: every figure of the homework, and the comparison of all algorithms.
# make experiments  ->  results/experiments/<name>/
#
# Each configuration is run `trials` times with seeds seed, seed+1, ...; `params` go to the
# algorithm's constructor (see README "Algorithms"); `tolerance` (default 0: run all
# iterations) is the |R̄_k - R̄_(k-1)| stopping rule.
name: hw4
trials: 10
seed: 0
num_samples: 25
max_iterations: 100

configurations:
  em_l3:   {label: "EM, λ = 3",  algorithm: em, params: {lam: 3.0},  tolerance: 1.0e-3}
  em_l7:   {label: "EM, λ = 7",  algorithm: em, params: {lam: 7.0},  tolerance: 1.0e-3}
  em_l25:  {label: "EM, λ = 25", algorithm: em, params: {lam: 25.0}, tolerance: 1.0e-3}
  pg_none: {label: "PG, no baseline, α = 0.1", algorithm: pg, params: {alpha: 0.1, baseline: none}}
  pg_a01:  {label: "PG, baseline, α = 0.1", algorithm: pg, params: {alpha: 0.1, baseline: mean}}
  pg_a02:  {label: "PG, baseline, α = 0.2", algorithm: pg, params: {alpha: 0.2, baseline: mean}}
  pg_a04:  {label: "PG, baseline, α = 0.4", algorithm: pg, params: {alpha: 0.4, baseline: mean}}
  pg_sigma: {label: "PG, learned σ (α = 0.4, σ ≥ 0.05)", algorithm: pg_sigma,
             params: {alpha: 0.4, alpha_sigma: 0.1, sigma_min: 0.05}}
  npg:     {label: "natural PG (KL step 0.5)", algorithm: npg, params: {kl: 0.5, sigma: 100.0}}
  reps:    {label: "REPS (ε = 0.5)", algorithm: reps, params: {epsilon: 0.5}}
  cmaes:   {label: "CMA-ES (cma, σ0 = 100)", algorithm: cmaes, params: {sigma: 100.0}}
  more:    {label: "MORE (ε = 0.5)", algorithm: more, params: {epsilon: 0.5, entropy_loss: 0.5}}

figures:
  q1_em_lambda:      {title: "EM: the temperature λ", configurations: [em_l3, em_l7, em_l25]}
  q2_pg_no_baseline: {title: "Policy gradient without a baseline (diverges)", configurations: [pg_none]}
  q3_pg_baseline:    {title: "Policy gradient with the mean baseline", configurations: [pg_none, pg_a01]}
  q4_pg_alpha:       {title: "Policy gradient: learning rate α", configurations: [pg_a01, pg_a02, pg_a04]}
  q5_learned_sigma:  {title: "Learned σ against fixed σ at α = 0.4", configurations: [pg_a04, pg_sigma]}
  all_algorithms:    {title: "All algorithms", configurations: [em_l7, pg_a04, pg_sigma, npg, reps, cmaes, more]}

# What the summary's "Checks" report: the homework's findings and the project's target.
# `label` may name {value} (or {values} for `increasing`, {label} for `best`); a check
# with neither min nor max is reported for scale (INFO).
checks:
  - {label: "EM λ = 7 final median {value} (spec ballpark about −73, wide spread)",
     configuration: em_l7, stat: final_median, min: -300, max: -10}
  - {label: "PG without baseline: {diverged}/{trials} trials diverged",
     configuration: pg_none, stat: diverged_fraction, min: 0.5}
  - {label: "PG with baseline: larger α is better (medians {values})",
     increasing: [pg_a01, pg_a02, pg_a04], stat: final_median}
  - {label: "PG α = 0.4 final median {value} (spec about −11)",
     configuration: pg_a04, stat: final_median, min: -20, max: -5}
  - {label: "learned σ beats fixed σ at α = 0.4 (medians {values})",
     increasing: [pg_a04, pg_sigma], stat: final_median}
  - {label: "best algorithm: {label}, final median {value} at {evaluations} evaluations (target ≥ −3.0)",
     best: true, stat: final_median, min: -3.0}
  - {label: "for scale: CMA-ES median {value} (IQR {final_q25} to {final_q75}); spec: −3.6 (−5.8 to −2.9)",
     configuration: cmaes, stat: final_median}
