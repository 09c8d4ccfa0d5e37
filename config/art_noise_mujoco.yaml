# Runtimes to a target on a robot's model on the MuJoCo engine: as config/art_noise.yaml
# (the same robots, quality the noise-free return of each iteration's recommendation),
# with the learners and baselines that reach the optimum on the exact MuJoCo model.
#   throw_experiments config/art_noise_mujoco.yaml   ->  results/experiments/art_noise_mujoco/
name: art_noise_mujoco
engine: mujoco
trials: 15
seed: 0
budget: 2500
r_star: -1.9954792    # config/art_mujoco.yaml's, noise-free
targets: [10, 1, 0.1, 0.01]

robots:
  landing_1mm:  {landing_noise: 0.001}
  landing_1cm:  {landing_noise: 0.01}
  landing_5cm:  {landing_noise: 0.05}
  action_1Nm:   {action_noise: 1.0}
  failures_20:  {failure_rate: 0.2}

configurations:
  gn:       {label: "gn (gray-box, defaults)", algorithm: gn}
  dmore:    {label: "dmore (defaults)", algorithm: dmore}
  pycma:    {label: "pycma CMA-ES, default population, σ0 = 100", algorithm: pycma, params: {sigma: 100.0}}
  uh_cma:   {label: "UH-CMA-ES (cma.NoiseHandler, σ0 = 100)", algorithm: uh_cma, params: {sigma: 100.0}}
  lq_cma:   {label: "lq-CMA-ES (σ0 = 100)", algorithm: lq_cma, params: {sigma: 100.0}}
