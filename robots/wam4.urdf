<?xml version="1.0"?>
<!--
  WAM-like 4-DOF arm for wamopt (not Barrett's official description).

  Kinematics: Barrett WAM Arm User's Manual (D1001), 4-DOF frame parameters, standard
  (Spong) DH, T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i):

      i     a [m]    alpha [rad]   d [m]   theta
      1     0        -pi/2         0       q1
      2     0        +pi/2         0       q2
      3     0.045    -pi/2         0.55    q3
      4    -0.045    +pi/2         0       q4
      tool  0        0             0.35    0

  Tool length: 0.35 m, the manual's value (libbarrett's wam4.conf uses 0.36 m).
  Joint limits [rad]: J1 +-2.6, J2 +-2.0, J3 +-2.8, J4 -0.9 .. +3.1.

  Frame conventions
  - World = `base_link`, the mounting plate; z up.  `wam_link0` is DH frame 0 at the
    shoulder, 0.35 m above the plate (the shoulder is roughly that high on the real arm).
  - URDF link `wam_link<i>` is DH frame i-1 rotated by q_i about its z axis, so each joint
    axis is the z axis of its parent link and joint i+1's origin is Tz(d_i) Tx(a_i)
    Rx(alpha_i): xyz = (a_i, 0, d_i), rpy = (alpha_i, 0, 0).  DH frame i therefore equals
    the origin frame of joint i+1; DH frame 4 composed with the tool row is `tool`.
  - `tool`: origin Tx(-0.045) Rx(pi/2) Tz(0.35) in `wam_link4`, i.e.
    xyz = (-0.045, -0.35, 0), rpy = (pi/2, 0, 0); its z axis points along the forearm.
  - Zero configuration: q = 0 points the whole arm straight up; `tool` is then at
    (0, 0, 1.25) in `base_link` (0.35 + 0.55 + 0.35; the +-0.045 m elbow offsets cancel).

  Collision geometry: one cylinder around the upper arm (wam_link3, shoulder to elbow,
  r = 0.06 m) and one around the forearm (wam_link4, elbow to tool, r = 0.05 m); these
  are the links that hit obstacles.  Visual geometry is cylinders and spheres only.
  Masses are libbarrett's (wam4.conf); inertias are rough solid-cylinder estimates.
-->
<robot name="wam4">
  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.30"/></geometry>
    </visual>
  </link>

  <link name="wam_link0">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.09"/></geometry>
    </visual>
  </link>
  <joint name="base_to_shoulder" type="fixed">
    <parent link="base_link"/>
    <child link="wam_link0"/>
    <origin xyz="0 0 0.35" rpy="0 0 0"/>
  </joint>

  <link name="wam_link1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="10.7677"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.04"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.16"/></geometry>
    </visual>
  </link>
  <joint name="wam_j1" type="revolute">
    <parent link="wam_link0"/>
    <child link="wam_link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="60" velocity="2.0"/>
  </joint>

  <link name="wam_link2">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3.8749"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.075"/></geometry>
    </visual>
  </link>
  <joint name="wam_j2" type="revolute">
    <parent link="wam_link1"/>
    <child link="wam_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" effort="60" velocity="2.0"/>
  </joint>

  <!-- Upper arm: along +z of this link from the shoulder (z = 0) to the elbow (z = 0.55). -->
  <link name="wam_link3">
    <inertial>
      <origin xyz="0 0 0.275" rpy="0 0 0"/>
      <mass value="1.8023"/>
      <inertia ixx="0.047" ixy="0" ixz="0" iyy="0.047" iyz="0" izz="0.002"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.275" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.55"/></geometry>
    </visual>
    <visual>
      <origin xyz="0.045 0 0.55" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.0225 0 0.275" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.61"/></geometry>
    </collision>
  </link>
  <joint name="wam_j3" type="revolute">
    <parent link="wam_link2"/>
    <child link="wam_link3"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="30" velocity="2.0"/>
  </joint>

  <!-- Forearm: from (-0.045, 0, 0) along -y of this link to the tool, 0.35 m. -->
  <link name="wam_link4">
    <inertial>
      <origin xyz="-0.045 -0.175 0" rpy="1.5707963267948966 0 0"/>
      <mass value="1.0651"/>
      <inertia ixx="0.011" ixy="0" ixz="0" iyy="0.011" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="-0.045 -0.175 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.35"/></geometry>
    </visual>
    <collision>
      <origin xyz="-0.045 -0.175 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.40"/></geometry>
    </collision>
  </link>
  <joint name="wam_j4" type="revolute">
    <parent link="wam_link3"/>
    <child link="wam_link4"/>
    <origin xyz="0.045 0 0.55" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.9" upper="3.1" effort="30" velocity="2.0"/>
  </joint>

  <link name="tool">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </visual>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="wam_link4"/>
    <child link="tool"/>
    <origin xyz="-0.045 -0.35 0" rpy="1.5707963267948966 0 0"/>
  </joint>
</robot>
