# config/contextual.yaml on the MuJoCo arm: its region and held-out targets, cgn, and one gn
# per held-out target; a budget of 5000 rollouts (MuJoCo's throw is not the homework's
# quadratic landing, and each rollout costs milliseconds).
# throw_experiments config/contextual_mujoco.yaml (make experiments-contextual runs it)
name: contextual_mujoco
engine: mujoco
trials: 15
seed: 0
budget: 5000
baseline_budget: 1000
region: [1.5, 0.5, 2.5, 1.5]
held_out: 5
errors: [0.05, 0.02, 0.01, 0.002]
baselines: [gn]

configurations:
  cgn:       {label: "cgn (quadratic features, 4 x 4 anchors of 3 rows)", algorithm: cgn}
  cgn_cubic: {label: "cgn (cubic features, 6 x 6 anchors of 3 rows)", algorithm: cgn, params: {features: cubic, anchors: 6}}
