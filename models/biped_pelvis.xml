<!--
  Biped "pelvis" of mjbridge: a rigid pelvis + trunk (head, arms, trunk: HAT) with rotational
  inertia, two hips W = 0.17 l0 apart, massless telescoping legs.

  Masses are fractions of one pedestrian (the crowd builder scales them by N/P); the legs are
  massless here, so their mass (2 x 0.161, Winter 2009, Table 4.1) is lumped at the two hips and
  the rigid body carries the whole pedestrian. Anthropometry (Winter, "Biomechanics and Motor
  Control of Human Movement", 4th ed., 2009, Fig. 4.1 and Table 4.1): HAT mass 0.678, HAT segment
  greater trochanter -> glenohumeral joint 0.288 H = 0.543 l0 (hip height l0 = 0.530 H), HAT
  centre of mass 0.626 of it above the hips (0.340 l0), radius of gyration about that centre
  0.496 of it (0.269 l0, sagittal and frontal axes); about the long axis de Leva (1996) trunk
  ratio 0.169 (0.092 l0). Composite (about the body's centre of mass, 0.2305 l0 above the hips):
  I_xx = 0.678 (0.269^2 + 0.1095^2) + 0.322 0.2305^2 = 0.0663,
  I_yy = I_xx + 0.322 0.085^2 = 0.0686, I_zz = 0.678 0.092^2 + 0.322 0.085^2 = 0.0081.

  The root "body" (origin at the midpoint between the hips) is on slides x, y, z and a ball
  joint "trunk" (orientation). The stance leg is the builder's tendon from the stance foot to the
  site "hip", which the runtime (mjbridge/mujoco/body_pelvis.py) puts on the stance-side hip and
  swaps at heel strike; "reach" is put on the other (swing-side) hip, where the heel-strike guard
  |reach - planned foot| = l0 is taken. "hip_left" / "hip_right" mark the two hip joints.
-->
<mujoco model="biped_pelvis">
  <worldbody>
    <body name="body" pos="0 0 1">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="trunk" type="ball"/>
      <inertial pos="0 0 0.2305" mass="1" diaginertia="0.0663 0.0686 0.0081"/>
      <geom name="mass" type="sphere" pos="0 0 0.2305" size="0.06" contype="0" conaffinity="0"
            mass="0" rgba="0.85 0.3 0.2 1"/>
      <geom name="pelvis" type="capsule" fromto="-0.085 0 0 0.085 0 0" size="0.04"
            contype="0" conaffinity="0" mass="0" rgba="0.4 0.4 0.5 1"/>
      <geom name="trunk" type="capsule" fromto="0 0 0.05 0 0 0.543" size="0.07" contype="0"
            conaffinity="0" mass="0" rgba="0.6 0.6 0.7 0.6"/>
      <site name="hip" pos="0.085 0 0" size="0.02"/>
      <site name="reach" pos="-0.085 0 0" size="0.02"/>
      <site name="hip_left" pos="-0.085 0 0" size="0.015"/>
      <site name="hip_right" pos="0.085 0 0" size="0.015"/>
    </body>
  </worldbody>
</mujoco>
