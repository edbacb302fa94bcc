<?xml version="1.0"?>
<!-- Macros of the ROBIN description: one standard D-H row, the snake cells, the rail. -->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">

  <!--
    PLACEHOLDER DYNAMICS, FOR KINEMATICS ONLY: not estimates of the real robot. Every link
    gets an isotropic inertia of 1e-4 x mass (kg m^2) with its centre of mass at the joint
    (no origin), the carriage 1.0 kg and each of the twelve D-H rows 0.2 kg (3.4 kg in all
    for variant full); every joint has effort="50" (N m). They are here because URDF
    parsers want an inertial per moving link; nothing in robin_pin computes dynamics with
    them (see docs/model.md). Do not use them for torques, gravity compensation or
    simulation. The values are kept as they are: tests and the compiled core compare
    models built from this description.
  -->
  <xacro:macro name="robin_inertial" params="mass">
    <inertial>
      <mass value="${mass}"/>
      <inertia ixx="${1e-4 * mass}" ixy="0" ixz="0" iyy="${1e-4 * mass}" iyz="0" izz="${1e-4 * mass}"/>
    </inertial>
  </xacro:macro>

  <!-- A cylinder of radius r from the origin along +x (length a), as visual and collision. -->
  <xacro:macro name="robin_segment_x" params="a r material">
    <visual>
      <origin xyz="${a / 2} 0 0" rpy="0 ${pi / 2} 0"/>
      <geometry><cylinder radius="${r}" length="${a}"/></geometry>
      <material name="${material}"/>
    </visual>
    <collision>
      <origin xyz="${a / 2} 0 0" rpy="0 ${pi / 2} 0"/>
      <geometry><cylinder radius="${r}" length="${a}"/></geometry>
    </collision>
  </xacro:macro>

  <!--
    One row of a standard D-H table: T_i^{i-1} = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
    (report eq. 4), with q_i = theta_i exactly. Since Rz and Tz commute, the revolute
    joint joint_${i} sits at Tz(d) in the parent link dh_${i-1}, turns about its z axis,
    and the fixed joint dh_${i}_fixed adds Tx(a) Rx(alpha): link dh_${i} is D-H frame i.
    Geometry in link cell_${i}: a segment of length d_visual ending at the joint (along
    z_{i-1}), an actuator cell box at the joint, a segment of length a along x_i.
  -->
  <xacro:macro name="robin_dh_row"
               params="i d a alpha lower upper velocity r d_visual:=None">
    <xacro:property name="dv" value="${d if d_visual == 'None' else float(d_visual)}"/>
    <joint name="joint_${i}" type="revolute">
      <parent link="dh_${i - 1}"/>
      <child link="cell_${i}"/>
      <origin xyz="0 0 ${d}" rpy="0 0 0"/>
      <axis xyz="0 0 1"/>
      <!-- effort="50" is a placeholder (kinematics only, see robin_inertial) -->
      <limit lower="${lower}" upper="${upper}" velocity="${velocity}" effort="50"/>
    </joint>
    <link name="cell_${i}">
      <xacro:robin_inertial mass="0.2"/>
      <!-- the actuator: a can of diameter 2.6 r and length 2.6 r on the joint axis -->
      <visual>
        <geometry><cylinder radius="${1.3 * r}" length="${2.6 * r}"/></geometry>
        <material name="robin_cell"/>
      </visual>
      <collision>
        <geometry><cylinder radius="${1.3 * r}" length="${2.6 * r}"/></geometry>
      </collision>
      <xacro:if value="${dv > 0}">
        <visual>
          <origin xyz="0 0 ${-dv / 2}" rpy="0 0 0"/>
          <geometry><cylinder radius="${r}" length="${dv}"/></geometry>
          <material name="robin_link"/>
        </visual>
        <collision>
          <origin xyz="0 0 ${-dv / 2}" rpy="0 0 0"/>
          <geometry><cylinder radius="${r}" length="${dv}"/></geometry>
        </collision>
      </xacro:if>
      <xacro:if value="${a > 0}">
        <xacro:robin_segment_x a="${a}" r="${r}" material="robin_link"/>
      </xacro:if>
    </link>
    <joint name="dh_${i}_fixed" type="fixed">
      <parent link="cell_${i}"/>
      <child link="dh_${i}"/>
      <origin xyz="${a} 0 0" rpy="${alpha} 0 0"/>
    </joint>
    <link name="dh_${i}"/>
  </xacro:macro>

  <!--
    Two-DoF actuator cells of the alternative ("snake") part, rows i, i+1, ... for cells
    k..count: each cell is the row pair (d=0, a=0, alpha=pi/2), (d=0, a=len_k, alpha=-pi/2),
    len_1 = L5, len_count = L7, the others L6 (Table 1; Table 2 rows 8-13). The last row is
    (0, L7, 0) when tail == 'row' (Table 1, the chain alone) or (0, 0, 0) followed by the
    end-effector compensation T_e^13 when tail == 'ee' (Table 2).
  -->
  <xacro:macro name="robin_cells" params="i k count tail">
    <xacro:robin_dh_row i="${i}" d="0" a="0" alpha="${pi / 2}"
                        lower="${-cell_limit}" upper="${cell_limit}" velocity="${cell_velocity}" r="${r_cell}"/>
    <xacro:if value="${k &lt; count}">
      <xacro:robin_dh_row i="${i + 1}" d="0" a="${L5 if k == 1 else L6}" alpha="${-pi / 2}"
                          lower="${-cell_limit}" upper="${cell_limit}" velocity="${cell_velocity}" r="${r_cell}"/>
      <xacro:robin_cells i="${i + 2}" k="${k + 1}" count="${count}" tail="${tail}"/>
    </xacro:if>
    <xacro:if value="${k == count and tail == 'row'}">
      <xacro:robin_dh_row i="${i + 1}" d="0" a="${L7}" alpha="0"
                          lower="${-cell_limit}" upper="${cell_limit}" velocity="${cell_velocity}" r="${r_cell}"/>
      <xacro:robin_ee parent="dh_${i + 1}" xyz="0 0 0" rpy="0 0 0"/>
    </xacro:if>
    <xacro:if value="${k == count and tail == 'ee'}">
      <xacro:robin_dh_row i="${i + 1}" d="0" a="0" alpha="0"
                          lower="${-cell_limit}" upper="${cell_limit}" velocity="${cell_velocity}" r="${r_cell}"/>
      <!-- T_e^13: translation L7 along x_13, z_e = x_13 (rpy of [[0,0,1],[1,0,0],[0,1,0]]) -->
      <link name="ee_link">
        <xacro:robin_segment_x a="${L7}" r="${r_cell}" material="robin_link"/>
      </link>
      <joint name="ee_link_fixed" type="fixed">
        <parent link="dh_${i + 1}"/>
        <child link="ee_link"/>
      </joint>
      <xacro:robin_ee parent="dh_${i + 1}" xyz="${L7} 0 0" rpy="${pi / 2} 0 ${pi / 2}"/>
    </xacro:if>
  </xacro:macro>

  <!--
    The end-effector frame `ee` (the probe holder frame) with the probe: a round probe of
    diameter probe_diameter and length probe_size on z_e, in front of ee. Round about z_e so
    that the probe's underside, its contact face, is probe_diameter / 2 below the z_e axis
    whatever the roll about it: at tilt 0 (z_e in the surface's tangent plane) the face is
    at h - probe_diameter / 2.
  -->
  <xacro:macro name="robin_ee" params="parent xyz rpy">
    <joint name="ee_fixed" type="fixed">
      <parent link="${parent}"/>
      <child link="ee"/>
      <origin xyz="${xyz}" rpy="${rpy}"/>
    </joint>
    <link name="ee">
      <visual>
        <origin xyz="0 0 ${probe_size / 2}" rpy="0 0 0"/>
        <geometry><cylinder radius="${probe_diameter / 2}" length="${probe_size}"/></geometry>
        <material name="robin_probe"/>
      </visual>
      <collision>
        <origin xyz="0 0 ${probe_size / 2}" rpy="0 0 0"/>
        <geometry><cylinder radius="${probe_diameter / 2}" length="${probe_size}"/></geometry>
      </collision>
    </link>
  </xacro:macro>

  <!-- The circumferential rail: a ring of `count` boxes round the pipe axis z_0, in link dh_0. -->
  <xacro:macro name="robin_rail_ring" params="k count radius">
    <xacro:property name="phi" value="${2 * pi * k / count}"/>
    <visual>
      <origin xyz="${radius * cos(phi)} ${radius * sin(phi)} 0" rpy="0 0 ${phi}"/>
      <geometry><box size="${rail_width} ${2.2 * pi * radius / count} ${rail_width}"/></geometry>
      <material name="robin_rail"/>
    </visual>
    <collision>
      <origin xyz="${radius * cos(phi)} ${radius * sin(phi)} 0" rpy="0 0 ${phi}"/>
      <geometry><box size="${rail_width} ${2.2 * pi * radius / count} ${rail_width}"/></geometry>
    </collision>
    <xacro:if value="${k + 1 &lt; count}">
      <xacro:robin_rail_ring k="${k + 1}" count="${count}" radius="${radius}"/>
    </xacro:if>
  </xacro:macro>
</robot>
