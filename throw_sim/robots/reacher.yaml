# Gymnasium's Reacher: a two-link arm on a table, hinges about z; the ball is thrown
# across the table from the fingertip and lands on it (the model's ground plane, z = 0).
model: gymnasium:envs/mujoco/assets/reacher.xml
joints: [joint0, joint1]
hand: fingertip
start: [0.0, 0.0]
kp: 300.0
kd: 20.0
ball: {radius: 0.01, mass: 0.005}
substeps: 2
integrator: implicitfast
target: [0.15, 0.1]
context_region: [-0.3, -0.3, 0.3, 0.3]
