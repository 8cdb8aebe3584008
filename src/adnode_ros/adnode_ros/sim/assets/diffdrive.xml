<!--
  Differential-drive robot on a 2 m x 2 m arena (centred on the origin), after the AD-NODE
  paper's appendix "Simulation Details": two torque-driven cylindrical wheels with contact
  priority and condim 6 (their sliding / torsional / rolling friction, written each control step
  by adnode_ros.sim.diffdrive from the friction field, wins over the floor's), hinge damping 0.1,
  RK4 integrator. Two frictionless support spheres (front, rear) keep the chassis level.
  Elliptic friction cones: with the default pyramidal cone (which adds |f_i|/mu_i over sliding,
  torsion and rolling into one budget) a turning robot on the slippery set skids sideways and
  jerks; the elliptic cone keeps the motion smooth.

  Units: m, kg, s. The robot's body frame "base" has its origin on the wheel axle, x forward,
  z up; the wheel axle is 0.05 m above the floor. On top of the chassis sit two 40 mm visual discs,
  red at +0.05 m (front) and blue at -0.05 m (rear); their top faces are 0.082 m above the floor
  (adnode_ros.sim.diffdrive.PATCH_HEIGHT).

  The overhead camera "overhead" looks straight down from 2.5 m; fovy 52 deg sees +-1.22 m at the
  floor and +-1.18 m at the patch height along the image's short side, i.e. the arena plus a 0.15 m
  margin. The floor inside the arena is tiled at run time by visual-only boxes coloured by the
  friction field (the sim adds them to this model before compiling).
-->
<mujoco model="diffdrive">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="RK4" cone="elliptic"/>

  <visual>
    <quality shadowsize="0" offsamples="0"/>
    <global offwidth="640" offheight="480"/>
    <headlight ambient="0.5 0.5 0.5" diffuse="0.4 0.4 0.4" specular="0 0 0"/>
  </visual>

  <default>
    <geom contype="1" conaffinity="1"/>
    <default class="visual">
      <geom contype="0" conaffinity="0" mass="0"/>
    </default>
    <default class="wheel">
      <geom type="cylinder" size="0.05 0.01" zaxis="0 1 0" condim="6" priority="1"
            friction="2 0.005 0" mass="0.2" rgba="0.1 0.1 0.1 1"/>
      <joint type="hinge" axis="0 1 0" damping="0.1"/>
    </default>
    <default class="support">
      <!-- condim 1 with priority: a frictionless contact, so only the wheels carry traction -->
      <geom type="sphere" size="0.02" condim="1" priority="1" mass="0.05" rgba="0.6 0.6 0.6 1"/>
    </default>
  </default>

  <asset>
    <material name="patch_front" rgba="1 0 0 1" emission="1" specular="0"/>
    <material name="patch_rear" rgba="0 0 1 1" emission="1" specular="0"/>
  </asset>

  <worldbody>
    <camera name="overhead" pos="0 0 2.5" fovy="52"/>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.3 0.3 0.3 1"/>

    <body name="base" pos="0 0 0.05">
      <freejoint name="base"/>
      <geom name="chassis" type="box" size="0.1 0.07 0.03" mass="2" rgba="0.25 0.25 0.28 1"/>
      <geom name="support_front" class="support" pos="0.075 0 -0.03"/>
      <geom name="support_rear" class="support" pos="-0.075 0 -0.03"/>
      <geom name="patch_front" class="visual" type="cylinder" size="0.02 0.001"
            pos="0.05 0 0.031" material="patch_front"/>
      <geom name="patch_rear" class="visual" type="cylinder" size="0.02 0.001"
            pos="-0.05 0 0.031" material="patch_rear"/>
      <body name="left_wheel" pos="0 0.09 0">
        <joint name="left_wheel" class="wheel"/>
        <geom name="left_wheel" class="wheel"/>
      </body>
      <body name="right_wheel" pos="0 -0.09 0">
        <joint name="right_wheel" class="wheel"/>
        <geom name="right_wheel" class="wheel"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="left_wheel" joint="left_wheel" gear="1"/>
    <motor name="right_wheel" joint="right_wheel" gear="1"/>
  </actuator>
</mujoco>
