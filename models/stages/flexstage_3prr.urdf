<?xml version="1.0"?>
<!--
  flexstage 3-PRR monolithic flexure stage, planar x / y / theta_z. Sources of every number: README.md.
  Units: SI (m, kg, kg m^2, rad, N, N/m, N m/rad, V).
  The mechanism has two closed loops. URDF is a tree, so legs 2 and 3 end in massless "cut" frames at
  their platform hinges; <flexstage:loop_closure> welds each cut frame to the platform. Flexure hinge
  stiffness and the PEA drive constants are <flexstage:*> extension elements; standard URDF parsers skip them.
-->
<robot name="flexstage_3prr" xmlns:flexstage="https://example.invalid/flexstage/urdf/1">
  <flexstage:stage platform="platform" tool="tool"/>
  <flexstage:loop_closure joint="hinge_b2" link="platform">
    <origin xyz="-0.0129903810567666 -0.0225 0" rpy="0 0 0"/>
  </flexstage:loop_closure>
  <flexstage:loop_closure joint="hinge_b3" link="platform">
    <origin xyz="0.0129903810567666 -0.0225 0" rpy="0 0 0"/>
  </flexstage:loop_closure>

  <link name="base_link"/>

  <!-- leg 1: PEA-driven slider (prismatic), hinge A on the slider, 20 mm link, hinge B on the platform -->
  <joint name="act_1" type="prismatic">
    <parent link="base_link"/>
    <child link="slider_1"/>
    <origin xyz="0.03 0.015 0" rpy="0 0 3.141592653589793"/>
    <axis xyz="1 0 0"/>
    <limit lower="-5.0e-5" upper="5.0e-5" effort="1000" velocity="0.033"/>
    <flexstage:flexure stiffness="106222"/>
    <flexstage:actuator rest_extension_m="5.0e-5" max_acceleration_m_per_s2="1000" k_v_per_m="5.0e5" b_v_s_per_m="20" m_v_s2_per_m="5.0e-4" voltage_min_v="-20" voltage_max_v="120"/>
  </joint>
  <link name="slider_1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.00562"/>
      <inertia ixx="9.367e-08" ixy="0" ixz="0" iyy="2.342e-07" iyz="0" izz="2.342e-07"/>
    </inertial>
  </link>
  <joint name="hinge_a1" type="revolute">
    <parent link="slider_1"/>
    <child link="link_1"/>
    <origin xyz="0.01 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.008" upper="0.008" effort="0.1" velocity="1"/>
    <flexstage:flexure stiffness="8.96565"/>
  </joint>
  <link name="link_1">
    <inertial>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <mass value="0.00281"/>
      <inertia ixx="2.927e-08" ixy="0" ixz="0" iyy="1.171e-07" iyz="0" izz="9.952e-08"/>
    </inertial>
  </link>
  <joint name="hinge_b1" type="revolute">
    <parent link="link_1"/>
    <child link="platform"/>
    <origin xyz="0.02 0 0" rpy="0 0 -3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.008" upper="0.008" effort="0.1" velocity="1"/>
    <flexstage:flexure stiffness="8.96565"/>
  </joint>
  <link name="platform">
    <inertial>
      <origin xyz="0 -0.015 0" rpy="0 0 0"/>
      <mass value="0.03531"/>
      <inertia ixx="3.825e-06" ixy="0" ixz="0" iyy="3.825e-06" iyz="0" izz="7.062e-06"/>
    </inertial>
  </link>
  <joint name="tool_mount" type="fixed">
    <parent link="platform"/>
    <child link="tool"/>
    <origin xyz="0 -0.015 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>

  <!-- leg 2: PEA-driven slider (prismatic), hinge A on the slider, 20 mm link, hinge B on the platform -->
  <joint name="act_2" type="prismatic">
    <parent link="base_link"/>
    <child link="slider_2"/>
    <origin xyz="-0.0279903810567666 0.0184807621135332 0" rpy="0 0 -1.0471975511965976"/>
    <axis xyz="1 0 0"/>
    <limit lower="-5.0e-5" upper="5.0e-5" effort="1000" velocity="0.033"/>
    <flexstage:flexure stiffness="106222"/>
    <flexstage:actuator rest_extension_m="5.0e-5" max_acceleration_m_per_s2="1000" k_v_per_m="5.0e5" b_v_s_per_m="20" m_v_s2_per_m="5.0e-4" voltage_min_v="-20" voltage_max_v="120"/>
  </joint>
  <link name="slider_2">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.00562"/>
      <inertia ixx="9.367e-08" ixy="0" ixz="0" iyy="2.342e-07" iyz="0" izz="2.342e-07"/>
    </inertial>
  </link>
  <joint name="hinge_a2" type="revolute">
    <parent link="slider_2"/>
    <child link="link_2"/>
    <origin xyz="0.01 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.008" upper="0.008" effort="0.1" velocity="1"/>
    <flexstage:flexure stiffness="8.96565"/>
  </joint>
  <link name="link_2">
    <inertial>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <mass value="0.00281"/>
      <inertia ixx="2.927e-08" ixy="0" ixz="0" iyy="1.171e-07" iyz="0" izz="9.952e-08"/>
    </inertial>
  </link>
  <joint name="hinge_b2" type="revolute">
    <parent link="link_2"/>
    <child link="leg2_cut"/>
    <origin xyz="0.02 0 0" rpy="0 0 1.0471975511965976"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.008" upper="0.008" effort="0.1" velocity="1"/>
    <flexstage:flexure stiffness="8.96565"/>
  </joint>
  <link name="leg2_cut"/>

  <!-- leg 3: PEA-driven slider (prismatic), hinge A on the slider, 20 mm link, hinge B on the platform -->
  <joint name="act_3" type="prismatic">
    <parent link="base_link"/>
    <child link="slider_3"/>
    <origin xyz="-0.0020096189432334 -0.0334807621135332 0" rpy="0 0 1.0471975511965976"/>
    <axis xyz="1 0 0"/>
    <limit lower="-5.0e-5" upper="5.0e-5" effort="1000" velocity="0.033"/>
    <flexstage:flexure stiffness="106222"/>
    <flexstage:actuator rest_extension_m="5.0e-5" max_acceleration_m_per_s2="1000" k_v_per_m="5.0e5" b_v_s_per_m="20" m_v_s2_per_m="5.0e-4" voltage_min_v="-20" voltage_max_v="120"/>
  </joint>
  <link name="slider_3">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.00562"/>
      <inertia ixx="9.367e-08" ixy="0" ixz="0" iyy="2.342e-07" iyz="0" izz="2.342e-07"/>
    </inertial>
  </link>
  <joint name="hinge_a3" type="revolute">
    <parent link="slider_3"/>
    <child link="link_3"/>
    <origin xyz="0.01 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.008" upper="0.008" effort="0.1" velocity="1"/>
    <flexstage:flexure stiffness="8.96565"/>
  </joint>
  <link name="link_3">
    <inertial>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <mass value="0.00281"/>
      <inertia ixx="2.927e-08" ixy="0" ixz="0" iyy="1.171e-07" iyz="0" izz="9.952e-08"/>
    </inertial>
  </link>
  <joint name="hinge_b3" type="revolute">
    <parent link="link_3"/>
    <child link="leg3_cut"/>
    <origin xyz="0.02 0 0" rpy="0 0 -1.0471975511965976"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.008" upper="0.008" effort="0.1" velocity="1"/>
    <flexstage:flexure stiffness="8.96565"/>
  </joint>
  <link name="leg3_cut"/>
</robot>
