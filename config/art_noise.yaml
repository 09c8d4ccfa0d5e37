# Runtimes to a target on a robot's model (throw_sim's noise, failures and limits): the
# strongest learners and pycma's three baselines from θ0 = 0, each on every robot below,
# for the same budget. Quality is COCO's on noisy functions: after each iteration, the
# noise-free return (and landing) of the recommendation (a learner's final policy, a
# baseline's mean), evaluated in-process and not counted as a rollout.
#   throw_experiments config/art_noise.yaml (make experiments-noise runs it)
#   ->  results/experiments/art_noise/{summary.md, summary.csv, ecdf_<robot>.png, traces.json}
#
# Reported on seeds 0-14; gn's noise settings were picked on seeds 100-114.
name: art_noise
trials: 15
seed: 0
budget: 2500
r_star: -1.5979644    # the default model's optimum, noise-free
targets: [10, 1, 0.1, 0.01]

robots:
  landing_1mm:  {landing_noise: 0.001}
  landing_1cm:  {landing_noise: 0.01}
  landing_5cm:  {landing_noise: 0.05}
  action_1Nm:   {action_noise: 1.0}        # about 1 cm of scatter at the optimum
  failures_20:  {failure_rate: 0.2}

configurations:
  gn:       {label: "gn (gray-box, defaults)", algorithm: gn}
  dmore:    {label: "dmore (defaults)", algorithm: dmore}
  cmaes:    {label: "cmaes (population 25, σ0 = 100)", algorithm: cmaes, params: {sigma: 100.0}}
  pycma:    {label: "pycma CMA-ES, default population, σ0 = 100", algorithm: pycma, params: {sigma: 100.0}}
  uh_cma:   {label: "UH-CMA-ES (cma.NoiseHandler, σ0 = 100)", algorithm: uh_cma, params: {sigma: 100.0}}
  lq_cma:   {label: "lq-CMA-ES (σ0 = 100)", algorithm: lq_cma, params: {sigma: 100.0}}
