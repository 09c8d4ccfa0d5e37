# Runtimes to a target on the MuJoCo engine (throw_sim engine mujoco): the strongest
# learners and both pycma baselines from θ0 = 0, and gn and dmore started from the
# homework model's best policy (the transfer), through the same in-process evaluator
# and budget.
#   throw_experiments config/art_mujoco.yaml   ->  results/experiments/art_mujoco/
#
# r_star: the best return found for this engine by
#   python -m throw_experiments.optimum --engine mujoco --seeds 10 --iterations 150
# (gn runs polished by BFGS and Nelder-Mead; docs/mujoco.md).
name: art_mujoco
engine: mujoco
trials: 15
seed: 0
budget: 2500
r_star: -1.9954792
targets: [10, 1, 0.1, 0.01, 0.001]

configurations:
  gn:       {label: "gn (gray-box, defaults)", algorithm: gn}
  dmore:    {label: "dmore (defaults)", algorithm: dmore}
  more:     {label: "MORE (defaults)", algorithm: more}
  lq_cma:   {label: "lq-CMA-ES (σ0 = 100)", algorithm: lq_cma, params: {sigma: 100.0}}
  pycma:    {label: "pycma CMA-ES, default population, σ0 = 100", algorithm: pycma, params: {sigma: 100.0}}
  gn_hw4:   {label: "gn from the homework model's best policy", algorithm: gn,
             start: [1.404977, -243.3554, -1028.751, -1416.758, -2743.054,
                     1.378229, -167.854, -765.2671, -1060.68, -2065.957]}
  dmore_hw4: {label: "dmore from the homework model's best policy", algorithm: dmore,
              start: [1.404977, -243.3554, -1028.751, -1416.758, -2743.054,
                      1.378229, -167.854, -765.2671, -1060.68, -2065.957]}
