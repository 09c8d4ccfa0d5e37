# The homework's two-link arm on MuJoCo (throw_sim/arm.xml, docs/mujoco.md): its throw
# in the vertical x-y plane with y up, the ball measured at the last step. Its gains,
# target, region and substeps are the simulator's parameters' defaults.
model: throw_sim/arm.xml
joints: [shoulder, elbow]
hand: hand
start: [-3.141592653589793, 0.0]
rule: plane
