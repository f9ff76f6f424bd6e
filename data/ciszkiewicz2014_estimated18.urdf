<?xml version="1.0"?>
<robot name="ciszkiewicz2014_spherical">
  <link name="tibia"/>
  <link name="femur"/>
  <joint name="knee" type="spherical">
    <parent link="tibia"/>
    <child link="femur"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <pivot parent_point="A3" child_point="A3f"/>
  </joint>
  <kneeopt version="1" fixed="tibia" moving="femur" femur="femur" tibia="tibia" side="right">
    <point name="A1" link="tibia" xyz="0.0167 -0.0023 -0.0007" param="a1"/>
    <point name="A2" link="tibia" xyz="-0.0225 -0.0168 -0.0061" param="a2"/>
    <point name="A3" link="tibia" xyz="-0.0025 0.0188 -0.0108" param="a3"/>
    <point name="B1" link="femur" xyz="-0.0061 0.0068 0.0065" param="b1f"/>
    <point name="B2" link="femur" xyz="0.0002 -0.0011 0.0022" param="b2f"/>
    <point name="A3f" link="femur" xyz="-0.0042 -0.0006 -0.0081" param="a3f"/>
    <closure name="d11" type="distance" point1="A1" point2="B1" length="0.0367" param="d11"/>
    <closure name="d22" type="distance" point1="A2" point2="B2" length="0.0446" param="d22"/>
    <driver name="delta" type="angle" vertex="A1" point1="A2" point2="B1"/>
  </kneeopt>
</robot>
