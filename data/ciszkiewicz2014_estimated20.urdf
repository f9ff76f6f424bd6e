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
    <point name="A1" link="tibia" xyz="0.0161 -0.0058 -0.0001" param="a1"/>
    <point name="A2" link="tibia" xyz="-0.0231 -0.018 -0.0049" param="a2"/>
    <point name="A3" link="tibia" xyz="-0.003 0.02 -0.01" param="a3"/>
    <point name="B1" link="femur" xyz="-0.0039 0.006 0.0088" param="b1f"/>
    <point name="B2" link="femur" xyz="0 0.0001 0.0032" param="b2f"/>
    <point name="A3f" link="femur" xyz="-0.0031 0.0004 -0.0069" param="a3f"/>
    <closure name="d11" type="distance" point1="A1" point2="B1" length="0.0388" param="d11"/>
    <closure name="d22" type="distance" point1="A2" point2="B2" length="0.0456" param="d22"/>
    <driver name="delta" type="angle" vertex="A1" point1="A2" point2="B1"/>
  </kneeopt>
</robot>
