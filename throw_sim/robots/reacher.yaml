# Gymnasium's Reacher: a two-link arm on a table, hinges about z; the ball is thrown
# from the fingertip, 1 cm above the table, and lands on it (the ground plane, z = 0):
# a flick, its landings within about 10 cm of the fingertip.
model: gymnasium:envs/mujoco/assets/reacher.xml
joints: [joint0, joint1]
hand: fingertip
start: [0.0, 0.0]
kp: 300.0
kd: 20.0
ball: {radius: 0.01, mass: 0.005}
substeps: 2
integrator: implicitfast
target: [0.18, 0.06]
context_region: [0.14, -0.12, 0.21, 0.12]
