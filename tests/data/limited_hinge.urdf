<?xml version="1.0"?>
<!--
  A hinge knee: femur fixed, the tibia on one revolute joint about the medial axis (-z: the joint's coordinate
  is Grood-Suntay flexion), limited to
  -0.1 .. 2.0 rad (-5.73 .. 114.59 deg). Frames ISB-like (x anterior, y proximal, z lateral; a right knee),
  coincident at 0. For tests that a driver other than the joint (Grood-Suntay flexion) keeps the joint's limit.
-->
<robot name="limited_hinge">
  <link name="femur"/>
  <link name="tibia"/>
  <joint name="knee" type="revolute">
    <parent link="femur"/>
    <child link="tibia"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.1" upper="2.0" effort="0" velocity="0"/>
  </joint>
  <kneeopt version="1" fixed="femur" moving="tibia" femur="femur" tibia="tibia" side="right">
    <point name="T" link="tibia" xyz="0.0 -0.3 0.0"/>
  </kneeopt>
</robot>
