<?xml version="1.0"?>
<!--
  SRDF of the ROBIN robot: the `home` posture and the collision pairs of touching links.
  Takes the same arguments as ../urdf/robin.urdf.xacro (only variant and cells matter).
-->
<robot name="robin" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="variant" default="full"/>
  <xacro:arg name="cells" default="3"/>
  <xacro:property name="variant" value="$(arg variant)"/>
  <xacro:property name="cells" value="${int($(arg cells))}"/>

  <!-- home: the arm along the pipe at about 8 cm above the surface, the probe at 3 cm
       (default lengths); snake cells beyond the report's three repeat the middle cell. -->
  <xacro:property name="arm_home" value="${[-0.0609, 0.0327, 0.3078, 0.2696, 0.1022, 0.1817, 0.1264]}"/>
  <xacro:property name="cell_first" value="${[-0.1748, -0.1289]}"/>
  <xacro:property name="cell_middle" value="${[-0.0145, -0.3718]}"/>
  <xacro:property name="cell_last" value="${[0.0695, -0.8934]}"/>
  <xacro:property name="snake_home"
                  value="${(cell_first + cell_middle * (cells - 2) + cell_last) if cells &gt; 1 else cell_last}"/>
  <xacro:property name="home"
                  value="${arm_home if variant == 'conventional' else (snake_home if variant == 'alternative' else arm_home + snake_home)}"/>
  <!-- links with geometry, in chain order -->
  <xacro:property name="chain"
                  value="${(['dh_0'] if variant != 'alternative' else []) + ['cell_%d' % (i + 1) for i in python.range(len(home))] + (['ee_link'] if variant == 'full' else []) + ['ee']}"/>

  <xacro:macro name="home_joints" params="i">
    <joint name="joint_${i + 1}" value="${home[i]}"/>
    <xacro:if value="${i + 1 &lt; len(home)}"><xacro:home_joints i="${i + 1}"/></xacro:if>
  </xacro:macro>
  <group_state name="home" group="all">
    <xacro:home_joints i="0"/>
  </group_state>

  <!-- links up to three apart along the chain touch through zero-length D-H rows -->
  <xacro:macro name="adjacent" params="i">
    <disable_collisions link1="${chain[i]}" link2="${chain[i + 1]}" reason="Adjacent"/>
    <xacro:if value="${i + 2 &lt; len(chain)}">
      <disable_collisions link1="${chain[i]}" link2="${chain[i + 2]}" reason="Adjacent"/>
      <xacro:if value="${i + 3 &lt; len(chain)}">
        <disable_collisions link1="${chain[i]}" link2="${chain[i + 3]}" reason="Adjacent"/>
      </xacro:if>
      <xacro:adjacent i="${i + 1}"/>
    </xacro:if>
  </xacro:macro>
  <xacro:adjacent i="0"/>
</robot>
