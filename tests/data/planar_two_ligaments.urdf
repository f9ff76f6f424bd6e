<?xml version="1.0"?>
<!--
  A planar knee in the sagittal plane (x anterior, y proximal, z lateral; a right knee): the femur is fixed and
  the tibia moves in the plane on a chain of three joints, tx (prismatic along x), ty (prismatic along y) and rz
  (revolute about z), so that its pose is (x, y, rz). Two distance closures, the ACL and the PCL, each of the
  length it has at extension (every joint at 0, where all frames coincide), leave one degree of freedom.
  Insertions [mm], the crossed four-bar's: ACL femur (-10, 15, 0), tibia (12, -12, 0); PCL femur (8, 8, 0),
  tibia (-14, -16, 0). At every tibial rotation the tibia's origin is where two circles meet (radius |ACL| about
  ACL_f - R ACL_t, radius |PCL| about PCL_f - R PCL_t), at two points at every angle: two assemblies all round
  the circle of rz. Numbers of the project's own, for tests against that closed form.
-->
<robot name="planar_two_ligaments">
  <link name="femur"/>
  <link name="slide_x"/>
  <link name="slide_y"/>
  <link name="tibia"/>
  <joint name="tx" type="prismatic">
    <parent link="femur"/>
    <child link="slide_x"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.1" effort="0" velocity="0"/>
  </joint>
  <joint name="ty" type="prismatic">
    <parent link="slide_x"/>
    <child link="slide_y"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="0.1" effort="0" velocity="0"/>
  </joint>
  <joint name="rz" type="revolute">
    <parent link="slide_y"/>
    <child link="tibia"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265358979" upper="3.14159265358979" effort="0" velocity="0"/>
  </joint>
  <kneeopt version="1" fixed="femur" moving="tibia" femur="femur" tibia="tibia" side="right">
    <point name="ACL_f" link="femur" xyz="-0.010 0.015 0.0"/>
    <point name="PCL_f" link="femur" xyz="0.008 0.008 0.0"/>
    <point name="ACL_t" link="tibia" xyz="0.012 -0.012 0.0"/>
    <point name="PCL_t" link="tibia" xyz="-0.014 -0.016 0.0"/>
    <closure name="ACL" type="distance" point1="ACL_f" point2="ACL_t" length="0.034828149534535996"/>
    <closure name="PCL" type="distance" point1="PCL_f" point2="PCL_t" length="0.032557641192199416"/>
  </kneeopt>
</robot>
