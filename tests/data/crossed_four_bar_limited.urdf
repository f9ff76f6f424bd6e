<?xml version="1.0"?>
<!--
  The crossed four-bar knee of crossed_four_bar.urdf with the tibial PCL insertion moved to (-11, -15.5, 0) mm
  (the PCL 30.22 mm, the tibia's link 23.26 mm): 19.31 + 34.83 > 23.26 + 30.22, not Grashof, so the ACL no
  longer turns through the whole circle. From extension, acl_femur reaches a fold (the tibia's link and the PCL
  in line) at about -131.8 deg one way and, passing 180 deg, at about 190.9 deg (-169.1 deg) the other; between
  -169.1 and -131.8 deg the linkage does not close. Numbers of the project's own, for tests of the branch's
  interval on a circle.

  The file it derives from:
  A crossed four-bar knee in the sagittal plane (x anterior, y proximal, z lateral; a right knee): the femur is
  fixed, the tibia hangs from it on a chain through a rigid ACL link (a revolute at each insertion, axes along z),
  and the PCL is a fixed-length link (a distance closure). All frames coincide at extension (every joint at 0).
  Insertions [mm]: ACL femur (-10, 15, 0), tibia (12, -12, 0); PCL femur (8, 8, 0), tibia (-14, -16, 0).
  Links: femur (ACL_f to PCL_f) 19.31 mm, tibia (ACL_t to PCL_t) 26.31 mm, ACL 34.83 mm, PCL 32.56 mm: the
  shortest link is fixed and 19.31 + 34.83 <= 26.31 + 32.56 (Grashof), so the linkage is a double crank: the ACL
  turns through the whole circle and both assemblies (crossed, as at extension, and uncrossed) exist at every
  angle of it. The numbers are the project's own, for tests against the closed form (two circles' intersection).
-->
<robot name="crossed_four_bar_limited">
  <link name="femur"/>
  <link name="acl"/>
  <link name="tibia"/>
  <joint name="acl_femur" type="revolute">
    <parent link="femur"/>
    <child link="acl"/>
    <pivot parent_point="ACL_f" child_point="ACL_f_on_acl"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265358979" upper="3.14159265358979" effort="0" velocity="0"/>
  </joint>
  <joint name="acl_tibia" type="revolute">
    <parent link="acl"/>
    <child link="tibia"/>
    <pivot parent_point="ACL_t_on_acl" child_point="ACL_t"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265358979" upper="3.14159265358979" effort="0" velocity="0"/>
  </joint>
  <kneeopt version="1" fixed="femur" moving="tibia" femur="femur" tibia="tibia" side="right">
    <point name="ACL_f" link="femur" xyz="-0.010 0.015 0.0"/>
    <point name="PCL_f" link="femur" xyz="0.008 0.008 0.0"/>
    <point name="ACL_f_on_acl" link="acl" xyz="-0.010 0.015 0.0"/>
    <point name="ACL_t_on_acl" link="acl" xyz="0.012 -0.012 0.0"/>
    <point name="ACL_t" link="tibia" xyz="0.012 -0.012 0.0"/>
    <point name="PCL_t" link="tibia" xyz="-0.011 -0.0155 0.0"/>
    <closure name="PCL" type="distance" point1="PCL_f" point2="PCL_t" length="0.03022002647252315"/>
    <probe name="ACL" point1="ACL_f" point2="ACL_t"/>
  </kneeopt>
</robot>
