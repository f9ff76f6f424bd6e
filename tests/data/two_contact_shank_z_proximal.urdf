<?xml version="1.0"?>
<!--
  The two-contact test knee (Feikes 2003 numbers) with other link names and a shank frame whose z is
  proximal and y medial (x anterior): the shank declares its axes with <bone>.
-->
<robot name="two_contact_shank_z_proximal">
  <link name="shank"/>
  <link name="thigh"/>
  <joint name="thigh_free" type="floating">
    <parent link="shank"/>
    <child link="thigh"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
  </joint>
  <kneeopt version="1" fixed="shank" moving="thigh" femur="thigh" tibia="shank" side="right">
    <bone link="shank" anterior="x" proximal="z" lateral="-y"/>
    <point name="C_med" link="thigh" xyz="-0.0050 0.0006 -0.0223"/>
    <point name="C_lat" link="thigh" xyz="0.0050 -0.0006 0.0223"/>
    <point name="ACL_f" link="thigh" xyz="-0.0278 0.0127 0.0050"/>
    <point name="PCL_f" link="thigh" xyz="-0.0206 -0.0043 -0.0157"/>
    <point name="MCL_f" link="thigh" xyz="-0.0097 0.0102 -0.0423"/>
    <point name="P_med" link="shank" xyz="-0.0050 0.0223 -0.0202"/>
    <point name="P_lat" link="shank" xyz="0.0050 -0.0223 -0.0202"/>
    <point name="ACL_t" link="shank" xyz="0.0 0.0 -0.0152"/>
    <point name="PCL_t" link="shank" xyz="-0.0303 0.0024 -0.0237"/>
    <point name="MCL_t" link="shank" xyz="0.0012 0.0036 -0.0672"/>
    <closure name="medial" type="sphere_plane" sphere="C_med" radius="0.0208" plane_point="P_med" normal="0 0 1"/>
    <closure name="lateral" type="sphere_plane" sphere="C_lat" radius="0.0196" plane_point="P_lat" normal="0 0 1"/>
    <closure name="ACL" type="distance" point1="ACL_f" point2="ACL_t" length="0.0397020150622106"/>
    <closure name="PCL" type="distance" point1="PCL_f" point2="PCL_t" length="0.025442877195789"/>
    <closure name="MCL" type="distance" point1="MCL_f" point2="MCL_t" length="0.0872196078872177"/>
  </kneeopt>
</robot>
