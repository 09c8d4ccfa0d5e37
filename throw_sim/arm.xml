<!-- The throwing arm of docs/task.md as a MuJoCo model (throw_sim engine `mujoco`).

  The plane of the throw is the world x-y plane with y up, as the spec's: gravity is
  -10 m/s^2 along y, and the hinges turn about -z, so with the links along +y at qpos 0
  a joint angle is measured from the +y axis and (-pi, 0) hangs straight down. Two rigid
  links of 1 m and 1 kg (capsules of radius 2 cm: 0.338 kg m^2 about the joint), a ball
  of 10 g held at the hand by a weld until the release, a floor 30 m below the shoulder
  that no throw reaches. Each joint has a position and a velocity actuator, whose gains
  the engine sets to the model's kp and kd: together the spec's PD controller, so that
  the control is an open-loop sequence (the DMP's desired angle and velocity). The
  engine also sets the timestep (the control step dt over `substeps`) and the gravity.
-->
<mujoco model="ball_throw_arm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 -10 0" integrator="implicitfast"/>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" pos="0 -30 0" zaxis="0 1 0" size="60 60 0.1"
          contype="1" conaffinity="1"/>
    <body name="upper">
      <joint name="shoulder" type="hinge" axis="0 0 -1"/>
      <geom name="upper" type="capsule" fromto="0 0 0 0 1 0" size="0.02" mass="1"/>
      <body name="fore" pos="0 1 0">
        <joint name="elbow" type="hinge" axis="0 0 -1"/>
        <geom name="fore" type="capsule" fromto="0 0 0 0 1 0" size="0.02" mass="1"/>
        <site name="hand" pos="0 1 0"/>
      </body>
    </body>
    <!-- at the hand in the reference pose, so that the weld holds it there -->
    <body name="ball" pos="0 2 0">
      <freejoint name="ball"/>
      <geom name="ball" type="sphere" size="0.03" mass="0.01" contype="1" conaffinity="1"/>
    </body>
  </worldbody>
  <equality>
    <!-- a time constant of 5 ms: at least two physics steps for every substeps >= 4 -->
    <weld name="grip" body1="fore" body2="ball" solref="0.005 1"/>
  </equality>
  <actuator>
    <position name="shoulder_p" joint="shoulder" kp="1400"/>
    <velocity name="shoulder_v" joint="shoulder" kv="74.83314773547883"/>
    <position name="elbow_p" joint="elbow" kp="1400"/>
    <velocity name="elbow_v" joint="elbow" kv="74.83314773547883"/>
  </actuator>
  <sensor>
    <jointactuatorfrc name="u_shoulder" joint="shoulder"/>
    <jointactuatorfrc name="u_elbow" joint="elbow"/>
    <framepos name="ball" objtype="body" objname="ball"/>
  </sensor>
</mujoco>
