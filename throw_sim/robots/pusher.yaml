# Gymnasium's Pusher-v5: a seven-joint arm (PR2's right arm) over a table; its model has
# no gravity, so the description gives it. The ball leaves from the gripper's tip and
# lands on the table (the model's plane, z = -0.325).
model: gymnasium:envs/mujoco/assets/pusher_v5.xml
joints: [r_shoulder_pan_joint, r_shoulder_lift_joint, r_upper_arm_roll_joint,
         r_elbow_flex_joint, r_forearm_roll_joint, r_wrist_flex_joint, r_wrist_roll_joint]
hand: tips_arm
start: [0.0, 0.0, 0.0, -0.5, 0.0, -0.5, 0.0]
kp: 300.0
kd: 20.0
ball: {radius: 0.02, mass: 0.05}
gravity: 9.81
substeps: 2
integrator: implicitfast
target: [0.9, -0.4]
context_region: [0.6, -1.0, 1.1, 0.0]
