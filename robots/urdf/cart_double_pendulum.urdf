<?xml version="1.0"?>
<!-- The paper's cart double pendulum (DESIGN.md): a cart (1.5 kg) on a rail along x, actuated by
     a horizontal force (effort limit 100 N), carrying two uniform rods (0.5 kg × 0.5 m and
     0.75 kg × 0.75 m) on passive hinges about y. q = (cart x, θ₁, θ₂ − θ₁): angles from upright,
     the second relative to the first (robots/src/cart_double_pendulum.rs uses absolute angles). -->
<robot name="cart_double_pendulum">
  <link name="world"/>
  <joint name="cart_slider" type="prismatic">
    <parent link="world"/>
    <child link="cart"/>
    <axis xyz="1 0 0"/>
    <limit lower="-5" upper="5" effort="100" velocity="20"/>
  </joint>
  <link name="cart">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <joint name="pole1_hinge" type="revolute">
    <parent link="cart"/>
    <child link="pole1"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1000" upper="1000" effort="0" velocity="100"/>
  </joint>
  <link name="pole1">
    <inertial>
      <origin xyz="0 0 0.25"/>
      <mass value="0.5"/>
      <!-- thin rod about its centre: m L² / 12 -->
      <inertia ixx="0.010416666666666666" ixy="0" ixz="0" iyy="0.010416666666666666" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="pole2_hinge" type="revolute">
    <parent link="pole1"/>
    <child link="pole2"/>
    <origin xyz="0 0 0.5"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1000" upper="1000" effort="0" velocity="100"/>
  </joint>
  <link name="pole2">
    <inertial>
      <origin xyz="0 0 0.375"/>
      <mass value="0.75"/>
      <inertia ixx="0.03515625" ixy="0" ixz="0" iyy="0.03515625" iyz="0" izz="0"/>
    </inertial>
  </link>
</robot>
