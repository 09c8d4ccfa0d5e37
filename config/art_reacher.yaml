# Runtimes to a landing within 5 cm, 1 cm and 2 mm of the target on Gymnasium's reacher
# (throw_sim -p robot:=reacher, docs/robots.md): each trace is minus the landing miss of each
# iteration's recommendation (noise-free, in-process, not counted), R* = 0.
#   throw_experiments config/art_reacher.yaml   ->  results/experiments/art_reacher/
#   make experiments-robots runs it and the other packaged robots'
name: art_reacher
arm: reacher
trials: 15
seed: 0
budget: 5000
targets: [0.05, 0.01, 0.002]

configurations:
  cmaes:    {label: "cmaes (defaults)", algorithm: cmaes}
  gn:       {label: "gn (defaults)", algorithm: gn}
  dmore:    {label: "dmore (defaults)", algorithm: dmore}
  pycma:    {label: "pycma CMA-ES, default population, σ0 = 100", algorithm: pycma, params: {sigma: 100.0}}
