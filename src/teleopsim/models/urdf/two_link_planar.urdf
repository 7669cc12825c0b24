<?xml version="1.0"?>
<!--
  The paper's two-link planar arm (Ounissi and Ben Romdhane 2020, Sec. V; teleopsim's
  TwoLinkPlanar): point masses m1 = 4 kg and m2 = 0.5 kg at the ends of links of length
  l1 = l2 = 0.5 m, moving in the vertical x-z plane under gravity (0, 0, -9.81).
  Both joints turn about -y, so that q1 is the angle of link 1 above the horizontal x axis and
  q2 the angle of link 2 relative to link 1 (counter-clockwise seen from -y, as in the paper's
  figure). A point mass has zero rotational inertia about its centre of mass.
-->
<robot name="two_link_planar">
  <link name="base"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="10" effort="100"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="10" effort="100"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
