<?xml version="1.0"?>
<!-- The quadrotor of Fan & Murphey (RSS 2016), as used in the paper's second experiment:
     mass 0.6 kg, J = diag(0.04, 0.0375, 0.0675) kg·m², arms of 0.2 m. Rotors 1..4 at +x, +y, −x, −y
     (massless links on fixed joints: their positions place the thrusters, see quadrotor.toml). -->
<robot name="quadrotor">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.04" ixy="0" ixz="0" iyy="0.0375" iyz="0" izz="0.0675"/>
    </inertial>
  </link>
  <link name="rotor1"/>
  <link name="rotor2"/>
  <link name="rotor3"/>
  <link name="rotor4"/>
  <joint name="arm1" type="fixed"><parent link="base"/><child link="rotor1"/><origin xyz="0.2 0 0"/></joint>
  <joint name="arm2" type="fixed"><parent link="base"/><child link="rotor2"/><origin xyz="0 0.2 0"/></joint>
  <joint name="arm3" type="fixed"><parent link="base"/><child link="rotor3"/><origin xyz="-0.2 0 0"/></joint>
  <joint name="arm4" type="fixed"><parent link="base"/><child link="rotor4"/><origin xyz="0 -0.2 0"/></joint>
</robot>
