<?xml version="1.0"?>
<!--
  The knee of the subject of jam_lenhart2015_subject.toml calibrated against her MRI (all 60 frames), every geometric parameter within 5 mm of its anatomical value
  (jam_lenhart2015_subject_anatomical.urdf). Written by kneeopt's subject kind. SI units.
  This copy: what `kneeopt solve problems/jam_lenhart2015_subject.toml` writes as jam_lenhart2015_subject_calibrated.urdf
  without its mesh visuals (her meshes are real data, not the project's); tests/test_subject.py checks that the run
  still writes these numbers. Used by problems/jam_lenhart2015_overground_subject.toml (her walk through her knee).
-->
<robot name="jam_lenhart2015_subject_calibrated">
  <link name="tibia_proximal_r"/>
  <link name="femur_distal_r"/>
  <joint name="femur_free" type="floating">
    <parent link="tibia_proximal_r"/>
    <child link="femur_distal_r"/>
    <origin xyz="0.000557430998229032 0.000341219262959673 0.00144676837022724" rpy="0.0196641843001729 0.0595624182803112 0.164400240713501"/>
  </joint>
  <kneeopt version="1" fixed="tibia_proximal_r" moving="femur_distal_r" femur="femur_distal_r" tibia="tibia_proximal_r" side="right">
    <point name="C_med" link="femur_distal_r" xyz="0.00598208951393985 0.00801628860951644 -0.0219389359917158" param="c_med"/>
    <point name="P_med" link="tibia_proximal_r" xyz="0.00434328322276709 -0.0221706367308757 -0.0148459042843492" param="p_med"/>
    <point name="C_lat" link="femur_distal_r" xyz="-0.000199698559827346 0.00236751426231912 0.0205537314001487" param="c_lat"/>
    <point name="P_lat" link="tibia_proximal_r" xyz="0.000268147290795747 -0.0217277677640892 0.0217119593423015" param="p_lat"/>
    <point name="ACL_f" link="femur_distal_r" xyz="-0.00219761243362918 0.00135318672031466 0.00916819999880541" param="acl_f"/>
    <point name="ACL_t" link="tibia_proximal_r" xyz="0.00507100000306007 -0.0163220000034728 -0.00108419999849765" param="acl_t"/>
    <point name="PCL_f" link="femur_distal_r" xyz="-0.00194657247973633 -0.00287074371318553 -0.00570900000474474" param="pcl_f"/>
    <point name="PCL_t" link="tibia_proximal_r" xyz="-0.0182279999792487 -0.0246160000099652 -0.011695599991488" param="pcl_t"/>
    <point name="MCL_f" link="femur_distal_r" xyz="0.00580715281591072 0.0202749999758819 -0.0378342044521883" param="mcl_f"/>
    <point name="MCL_t" link="tibia_proximal_r" xyz="0.0242339999882476 -0.0664380001056556 -0.00594200011534944" param="mcl_t"/>
    <closure name="medial" type="sphere_plane" sphere="C_med" plane_point="P_med" radius="0.0317717805793412" radius_param="medial_radius" normal="-0.118556541449595 0.940709474035028 -0.31782075442024"/>
    <closure name="lateral" type="sphere_plane" sphere="C_lat" plane_point="P_lat" radius="0.0230801147153073" radius_param="lateral_radius" normal="-0.0983974981933754 0.965265805638616 0.242032759795277"/>
    <closure name="ACL" type="distance" point1="ACL_f" point2="ACL_t" length="0.0223927253760919" param="ACL"/>
    <closure name="PCL" type="distance" point1="PCL_f" point2="PCL_t" length="0.0275868838445246" param="PCL"/>
    <closure name="MCL" type="distance" point1="MCL_f" point2="MCL_t" length="0.0964763727713043" param="MCL"/>
  </kneeopt>
</robot>
