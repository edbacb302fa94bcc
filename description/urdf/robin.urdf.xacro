<?xml version="1.0"?>
<!--
  ROBIN pipe-inspection robot (ADRA-2I report D5, Tables 1 and 2).
  Frame dh_0 of `full` and `conventional` is the world frame, its z axis the pipe axis.
  All lengths in metres, angles in radians, velocities in rad/s. See ../README.md.
-->
<robot name="robin" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="variant" default="full"/>
  <xacro:arg name="cells" default="3"/>
  <xacro:arg name="pipe_radius" default="0.203"/>
  <xacro:arg name="L1" default="0.30"/>
  <xacro:arg name="L2" default="0.10"/>
  <xacro:arg name="L3" default="0.25"/>
  <xacro:arg name="L4" default="0.25"/>
  <xacro:arg name="L5" default="0.12"/>
  <xacro:arg name="L6" default="0.12"/>
  <xacro:arg name="L7" default="0.10"/>
  <xacro:arg name="rail_limit" default="6.283185307179586"/>
  <xacro:arg name="arm_limit" default="2.9670597283903604"/>
  <xacro:arg name="cell_limit" default="2.0943951023931953"/>
  <xacro:arg name="rail_velocity" default="0.5"/>
  <xacro:arg name="arm_velocity" default="1.0"/>
  <xacro:arg name="cell_velocity" default="1.5"/>
  <xacro:arg name="base_xyz" default="0 0 0"/>
  <xacro:arg name="base_rpy" default="0 0 0"/>

  <xacro:property name="variant" value="$(arg variant)"/>
  <xacro:property name="cells" value="${int($(arg cells))}"/>
  <xacro:property name="R" value="${float($(arg pipe_radius))}"/>
  <xacro:property name="L1" value="${float($(arg L1))}"/>
  <xacro:property name="L2" value="${float($(arg L2))}"/>
  <xacro:property name="L3" value="${float($(arg L3))}"/>
  <xacro:property name="L4" value="${float($(arg L4))}"/>
  <xacro:property name="L5" value="${float($(arg L5))}"/>
  <xacro:property name="L6" value="${float($(arg L6))}"/>
  <xacro:property name="L7" value="${float($(arg L7))}"/>
  <xacro:property name="rail_limit" value="${float($(arg rail_limit))}"/>
  <xacro:property name="arm_limit" value="${float($(arg arm_limit))}"/>
  <xacro:property name="cell_limit" value="${float($(arg cell_limit))}"/>
  <xacro:property name="rail_velocity" value="${float($(arg rail_velocity))}"/>
  <xacro:property name="arm_velocity" value="${float($(arg arm_velocity))}"/>
  <xacro:property name="cell_velocity" value="${float($(arg cell_velocity))}"/>

  <!-- Derived sizes of the primitive geometry (not parameters). -->
  <xacro:property name="r_arm" value="${0.08 * L3}"/>
  <xacro:property name="r_cell" value="${0.12 * L6}"/>
  <xacro:property name="probe_size" value="${0.3 * L7}"/>
  <xacro:property name="probe_diameter" value="${0.4 * L7}"/>
  <xacro:property name="rail_width" value="${0.25 * (L1 - R)}"/>
  <xacro:property name="rail_radius" value="${R + 0.75 * rail_width}"/>

  <xacro:if value="${variant not in ('full', 'conventional', 'alternative')}">
    ${xacro.fatal('variant must be one of full, conventional, alternative; got ' + variant)}
  </xacro:if>
  <xacro:if value="${variant != 'conventional' and cells &lt; 1}">
    ${xacro.fatal('cells must be at least 1')}
  </xacro:if>
  <xacro:if value="${variant != 'alternative' and L1 &lt;= R}">
    ${xacro.fatal('L1 must exceed the pipe radius')}
  </xacro:if>

  <xacro:include filename="robin_macros.xacro"/>

  <material name="robin_rail"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="robin_cell"><color rgba="0.95 0.55 0.10 1"/></material>
  <material name="robin_link"><color rgba="0.75 0.77 0.80 1"/></material>
  <material name="robin_probe"><color rgba="0.10 0.45 0.85 1"/></material>

  <xacro:if value="${variant in ('full', 'conventional')}">
    <!-- dh_0: world frame on the pipe axis, carrying the fixed rail ring. -->
    <link name="dh_0">
      <xacro:robin_rail_ring k="0" count="24" radius="${rail_radius}"/>
    </link>
    <!-- Table 2 rows 1-7: rail travel about z_0, then the 6-DoF arm. -->
    <joint name="joint_1" type="revolute">
      <parent link="dh_0"/>
      <child link="cell_1"/>
      <axis xyz="0 0 1"/>
      <!-- effort="50" is a placeholder (kinematics only, see robin_inertial) -->
      <limit lower="${-rail_limit}" upper="${rail_limit}" velocity="${rail_velocity}" effort="50"/>
    </joint>
    <!-- The carriage on the rail; dh_1's z axis points radially to joint 2. -->
    <link name="cell_1">
      <!-- placeholder mass and inertia, kinematics only (robin_macros.xacro, robin_inertial) -->
      <xacro:robin_inertial mass="1.0"/>
      <visual>
        <origin xyz="0 ${-rail_radius} 0" rpy="0 0 0"/>
        <geometry><box size="${2 * rail_width} ${1.5 * rail_width} ${2 * rail_width}"/></geometry>
        <material name="robin_cell"/>
      </visual>
      <collision>
        <origin xyz="0 ${-rail_radius} 0" rpy="0 0 0"/>
        <geometry><box size="${2 * rail_width} ${1.5 * rail_width} ${2 * rail_width}"/></geometry>
      </collision>
    </link>
    <joint name="dh_1_fixed" type="fixed">
      <parent link="cell_1"/>
      <child link="dh_1"/>
      <origin xyz="0 0 0" rpy="${pi / 2} 0 0"/>
    </joint>
    <link name="dh_1"/>
    <xacro:robin_dh_row i="2" d="${L1}" a="0" alpha="${-pi / 2}" d_visual="${L1 - rail_radius}"
                        lower="${-arm_limit}" upper="${arm_limit}" velocity="${arm_velocity}" r="${r_arm}"/>
    <xacro:robin_dh_row i="3" d="${L2}" a="0" alpha="${-pi / 2}"
                        lower="${-arm_limit}" upper="${arm_limit}" velocity="${arm_velocity}" r="${r_arm}"/>
    <xacro:robin_dh_row i="4" d="0" a="0" alpha="${pi / 2}"
                        lower="${-arm_limit}" upper="${arm_limit}" velocity="${arm_velocity}" r="${r_arm}"/>
    <xacro:robin_dh_row i="5" d="${L3}" a="0" alpha="${-pi / 2}"
                        lower="${-arm_limit}" upper="${arm_limit}" velocity="${arm_velocity}" r="${r_arm}"/>
    <xacro:robin_dh_row i="6" d="0" a="0" alpha="${pi / 2}"
                        lower="${-arm_limit}" upper="${arm_limit}" velocity="${arm_velocity}" r="${r_arm}"/>
    <xacro:robin_dh_row i="7" d="${L4}" a="0" alpha="${pi / 2}"
                        lower="${-arm_limit}" upper="${arm_limit}" velocity="${arm_velocity}" r="${r_arm}"/>
  </xacro:if>

  <xacro:if value="${variant == 'conventional'}">
    <xacro:robin_ee parent="dh_7" xyz="0 0 0" rpy="0 0 0"/>
  </xacro:if>

  <xacro:if value="${variant == 'full'}">
    <!-- Table 2 rows 8-13 (cells=3) and T_e^13. -->
    <xacro:robin_cells i="8" k="1" count="${cells}" tail="ee"/>
  </xacro:if>

  <xacro:if value="${variant == 'alternative'}">
    <!-- Table 1 with base compensation T_0^b (eq. 3): `base` is frame b, dh_0 the chain base. -->
    <link name="base"/>
    <joint name="base_fixed" type="fixed">
      <parent link="base"/>
      <child link="dh_0"/>
      <origin xyz="$(arg base_xyz)" rpy="$(arg base_rpy)"/>
    </joint>
    <link name="dh_0"/>
    <xacro:robin_cells i="1" k="1" count="${cells}" tail="row"/>
  </xacro:if>
</robot>
