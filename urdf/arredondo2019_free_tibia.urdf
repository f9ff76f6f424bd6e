<?xml version="1.0"?>
<!--
  The 4-DoF knee of Arredondo Soto (2019), chapter 6: femur fixed, tibia moving; spheres of radius
  25 mm, centres 60 mm apart, on the tibia plane (Table 6.1); a floating tibia held by two sphere-on-plane closures.
  SPS chains ACL, PCL, MCL, LCL: spherical at A_i, prismatic <lig>_length, closure at B_i.
  Insertion points: Table 6.6 unless given (Table 6.3 did not survive in the source text).
  Written by kneeopt.kinds.knee4dof.model.knee4dof_urdf; SI units.
-->
<robot name="arredondo2019_free_tibia">
  <link name="femur"/>
  <link name="tibia"/>
  <joint name="tibia_free" type="floating">
    <parent link="femur"/>
    <child link="tibia"/>
    <origin xyz="0 0.05 0" rpy="0 0 0"/>
  </joint>
  <link name="ACL_upper"/>
  <link name="ACL_lower"/>
  <joint name="ACL_femur" type="spherical">
    <parent link="femur"/>
    <child link="ACL_upper"/>
    <origin xyz="0 0 0" rpy="0 -0.10492474977434667 2.348266246373532"/>
    <pivot parent_point="A_ACL" child_point="ACL_top"/>
  </joint>
  <joint name="ACL_length" type="prismatic">
    <parent link="ACL_upper"/>
    <child link="ACL_lower"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.027031193957664915" upper="0.030034659952961017" effort="0" velocity="0"/>
  </joint>
  <link name="PCL_upper"/>
  <link name="PCL_lower"/>
  <joint name="PCL_femur" type="spherical">
    <parent link="femur"/>
    <child link="PCL_upper"/>
    <origin xyz="0 0 0" rpy="0 -0.5401144968285477 1.9277807007653887"/>
    <pivot parent_point="A_PCL" child_point="PCL_top"/>
  </joint>
  <joint name="PCL_length" type="prismatic">
    <parent link="PCL_upper"/>
    <child link="PCL_lower"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.03384226531393843" upper="0.03760251701548714" effort="0" velocity="0"/>
  </joint>
  <link name="MCL_upper"/>
  <link name="MCL_lower"/>
  <joint name="MCL_femur" type="spherical">
    <parent link="femur"/>
    <child link="MCL_upper"/>
    <origin xyz="0 0 0" rpy="0 0.3022486504569118 1.103955652953573"/>
    <pivot parent_point="A_MCL" child_point="MCL_top"/>
  </joint>
  <joint name="MCL_length" type="prismatic">
    <parent link="MCL_upper"/>
    <child link="MCL_lower"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.0809310918823972" upper="0.08992343542488576" effort="0" velocity="0"/>
  </joint>
  <link name="LCL_upper"/>
  <link name="LCL_lower"/>
  <joint name="LCL_femur" type="spherical">
    <parent link="femur"/>
    <child link="LCL_upper"/>
    <origin xyz="0 0 0" rpy="0 0.3244528098958415 1.5525513854614452"/>
    <pivot parent_point="A_LCL" child_point="LCL_top"/>
  </joint>
  <joint name="LCL_length" type="prismatic">
    <parent link="LCL_upper"/>
    <child link="LCL_lower"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.04500505447136687" upper="0.05000561607929652" effort="0" velocity="0"/>
  </joint>
  <kneeopt version="1" fixed="femur" moving="tibia" femur="femur" tibia="tibia" side="left">
    <bone link="femur" anterior="x" proximal="-y" lateral="z"/>
    <bone link="tibia" anterior="x" proximal="-y" lateral="z"/>
    <point name="C_M" link="femur" xyz="0 0.025 -0.03" param="c_m"/>
    <point name="C_L" link="femur" xyz="0 0.025 0.03" param="c_l"/>
    <point name="O_t" link="tibia" xyz="0 0 0" param="o_t"/>
    <point name="D_M" link="tibia" xyz="0 0 -0.03" param="d_m"/>
    <point name="D_L" link="tibia" xyz="0 0 0.03" param="d_l"/>
    <point name="A_ACL" link="femur" xyz="0.0051193 0.0156729 -0.09266410000000001" param="a_acl"/>
    <point name="B_ACL" link="tibia" xyz="-0.0158335 -0.013039400000000001 -0.0895185" param="b_acl"/>
    <point name="ACL_top" link="ACL_upper" xyz="0 0 0" param="acl_top"/>
    <point name="ACL_end" link="ACL_lower" xyz="0.030034659952961017 0 0" param="acl_end"/>
    <point name="A_PCL" link="femur" xyz="-0.0087018 0.0422388 -0.0422467" param="a_pcl"/>
    <point name="B_PCL" link="tibia" xyz="-0.0199715 0.0224554 -0.0229102" param="b_pcl"/>
    <point name="PCL_top" link="PCL_upper" xyz="0 0 0" param="pcl_top"/>
    <point name="PCL_end" link="PCL_lower" xyz="0.03760251701548714 0 0" param="pcl_end"/>
    <point name="A_MCL" link="femur" xyz="-0.004610400000000001 0.0336192 -0.0898926" param="a_mcl"/>
    <point name="B_MCL" link="tibia" xyz="0.034026600000000004 0.06028026 -0.1166599" param="b_mcl"/>
    <point name="MCL_top" link="MCL_upper" xyz="0 0 0" param="mcl_top"/>
    <point name="MCL_end" link="MCL_lower" xyz="0.08992343542488576 0 0" param="mcl_end"/>
    <point name="A_LCL" link="femur" xyz="-0.0092292 0.0328432 0.1257161" param="a_lcl"/>
    <point name="B_LCL" link="tibia" xyz="-0.0083645 0.0302319 0.1097748" param="b_lcl"/>
    <point name="LCL_top" link="LCL_upper" xyz="0 0 0" param="lcl_top"/>
    <point name="LCL_end" link="LCL_lower" xyz="0.05000561607929652 0 0" param="lcl_end"/>
    <closure name="medial" type="sphere_plane" sphere="C_M" plane_point="D_M" radius="0.025" radius_param="radius_medial" normal="0 -1 0"/>
    <closure name="lateral" type="sphere_plane" sphere="C_L" plane_point="D_L" radius="0.025" radius_param="radius_lateral" normal="0 -1 0"/>
    <closure name="ACL_tibia" type="coincident" point1="ACL_end" point2="B_ACL"/>
    <closure name="PCL_tibia" type="coincident" point1="PCL_end" point2="B_PCL"/>
    <closure name="MCL_tibia" type="coincident" point1="MCL_end" point2="B_MCL"/>
    <closure name="LCL_tibia" type="coincident" point1="LCL_end" point2="B_LCL"/>
    <probe name="ACL" point1="A_ACL" point2="B_ACL"/>
    <probe name="PCL" point1="A_PCL" point2="B_PCL"/>
    <probe name="MCL" point1="A_MCL" point2="B_MCL"/>
    <probe name="LCL" point1="A_LCL" point2="B_LCL"/>
  </kneeopt>
</robot>
