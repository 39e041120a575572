<?xml version="1.0"?>
<!-- A 2-link planar arm for cspace-geodesic: both joints turn about z, the arm moves in the
     plane z = 0. Link 1 is 1.0 m long, link 2 0.8 m; boxes 0.1 m and 0.08 m thick. -->
<robot name="planar2">
  <link name="base_link">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.1"/></geometry>
    </collision>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265359" upper="3.14159265359" effort="10" velocity="1"/>
  </joint>
  <link name="link1">
    <collision>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <geometry><box size="1.0 0.1 0.1"/></geometry>
    </collision>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="10" velocity="1"/>
  </joint>
  <link name="link2">
    <collision>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <geometry><box size="0.8 0.08 0.08"/></geometry>
    </collision>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
