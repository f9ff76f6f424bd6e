<?xml version="1.0"?>
<!--
  A two-contact, three-ligament right knee written from kneeopt's README alone, for the tests.
  Numbers: Feikes, O'Connor and Zavatsky 2003 (J Biomech 36:125), as typed in metres by Ipuch/bioNC
  (examples/knee_parallel_mechanism/knee_feikes.py). Frames: x anterior, y proximal, z lateral (right knee);
  femur and tibia frames coincide at full extension. Tibia fixed, femur floating (the same knee, tree re-rooted): 6 - 5 closures = 1 DoF.
  Sphere radii and ligament lengths are those of the full-extension pose.
-->
<robot name="two_contact_tibia_fixed">
  <link name="tibia"/>
  <link name="femur"/>
  <joint name="femur_free" type="floating">
    <parent link="tibia"/>
    <child link="femur"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <kneeopt version="1" fixed="tibia" moving="femur" femur="femur" tibia="tibia" side="right">
    <point name="C_med" link="femur" xyz="-0.0050 0.0006 -0.0223"/>
    <point name="C_lat" link="femur" xyz="0.0050 -0.0006 0.0223"/>
    <point name="ACL_f" link="femur" xyz="-0.0278 0.0127 0.0050"/>
    <point name="PCL_f" link="femur" xyz="-0.0206 -0.0043 -0.0157"/>
    <point name="MCL_f" link="femur" xyz="-0.0097 0.0102 -0.0423"/>
    <point name="P_med" link="tibia" xyz="-0.0050 -0.0202 -0.0223"/>
    <point name="P_lat" link="tibia" xyz="0.0050 -0.0202 0.0223"/>
    <point name="ACL_t" link="tibia" xyz="0.0 -0.0152 0.0"/>
    <point name="PCL_t" link="tibia" xyz="-0.0303 -0.0237 -0.0024"/>
    <point name="MCL_t" link="tibia" xyz="0.0012 -0.0672 -0.0036"/>
    <closure name="medial" type="sphere_plane" sphere="C_med" radius="0.0208" plane_point="P_med" normal="0 1 0"/>
    <closure name="lateral" type="sphere_plane" sphere="C_lat" radius="0.0196" plane_point="P_lat" normal="0 1 0"/>
    <closure name="ACL" type="distance" point1="ACL_f" point2="ACL_t" length="0.0397020150622106"/>
    <closure name="PCL" type="distance" point1="PCL_f" point2="PCL_t" length="0.025442877195789"/>
    <closure name="MCL" type="distance" point1="MCL_f" point2="MCL_t" length="0.0872196078872177"/>
  </kneeopt>
</robot>
