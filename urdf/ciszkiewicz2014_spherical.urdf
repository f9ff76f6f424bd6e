<?xml version="1.0"?>
<!--
  Spherical model of the human knee (Ciszkiewicz and Knapczyk 2014, Fig. 1b):
  the tibia is fixed; the femur turns on a spherical pair whose centre is A3 on
  the tibia and A3f on the femur; the cruciate ligaments are fixed-length links
  A1B1 (d11) and A2B2 (d22) with spherical joints at both ends. One degree of
  freedom, driven by delta, the angle at A1 between A1->A2 and A1->B1 (Eq. 2.3).
  Parameters: the assumed initial set of section 2.4, in metres.
-->
<robot name="ciszkiewicz2014_spherical">
  <link name="tibia"/>
  <link name="femur"/>
  <joint name="knee" type="spherical">
    <parent link="tibia"/>
    <child link="femur"/>
    <pivot parent_point="A3" child_point="A3f"/>
  </joint>
  <kneeopt version="1" fixed="tibia" moving="femur" femur="femur" tibia="tibia" side="right">
    <point name="A1" link="tibia" xyz="0.0178 -0.0038 -0.0007" param="a1"/>
    <point name="A2" link="tibia" xyz="-0.0239 -0.0153 -0.0079" param="a2"/>
    <point name="A3" link="tibia" xyz="-0.0036 0.0170 -0.0093" param="a3"/>
    <point name="B1" link="femur" xyz="-0.0064 0.0048 0.0065" param="b1f"/>
    <point name="B2" link="femur" xyz="0.0018 -0.0023 0.0002" param="b2f"/>
    <point name="A3f" link="femur" xyz="-0.0056 -0.0001 -0.0070" param="a3f"/>
    <closure name="d11" type="distance" point1="A1" point2="B1" length="0.0366"/>
    <closure name="d22" type="distance" point1="A2" point2="B2" length="0.0443"/>
    <driver name="delta" type="angle" vertex="A1" point1="A2" point2="B1"/>
  </kneeopt>
</robot>
