<?xml version="1.0"?>
<!--
  silo-dem node plus the closed-loop flow controller (examples/flow_controller.rs); the same
  arguments and binary rule as flow_control.launch.py:

    ros2 launch silo_dem flow_control.launch.xml target_mass_rate_kg_per_s:=0.12
    ros2 launch launch_config/flow_control.launch.xml          # from a source checkout

  Installed (this file in <prefix>/share/silo_dem/): <prefix>/lib/silo_dem/silo-dem and
  <prefix>/lib/silo_dem/flow_controller; anywhere else `silo-dem` from PATH and the checkout's
  target/release/examples/flow_controller.
-->
<launch>
  <let name="installed_silo_dem" value="$(dirname)/../../lib/silo_dem/silo-dem"/>
  <let name="is_installed" value="$(eval &quot;os.path.normpath('$(dirname)').endswith(os.sep + os.path.join('share', 'silo_dem')) and os.access('$(var installed_silo_dem)', os.X_OK)&quot; 'os')"/>
  <arg name="silo_dem" description="path of the silo-dem executable"
       default="$(eval &quot;'$(var installed_silo_dem)' if $(var is_installed) else 'silo-dem'&quot;)"/>
  <arg name="flow_controller" description="path of the flow_controller executable"
       default="$(eval &quot;'$(dirname)/../../lib/silo_dem/flow_controller' if $(var is_installed) else '$(dirname)/../target/release/examples/flow_controller'&quot;)"/>
  <arg name="params_file" default="$(dirname)/params.yaml" description="ROS 2 params file of the silo node"/>
  <arg name="node_name" default="silo_dem"/>
  <arg name="target_mass_rate_kg_per_s" default="0.15" description="the controller's setpoint (kg/s), live"/>
  <arg name="node_options" default="" description="silo-dem node options, e.g. --record run.mcap"/>
  <arg name="controller_options" default="" description="flow_controller options, e.g. --record flow.mcap"/>
  <executable
      cmd="$(var silo_dem) node $(var node_options) --ros-args -r __node:=$(var node_name) --params-file $(var params_file)"
      output="screen" shell="true" sigterm_timeout="15"/>
  <executable
      cmd="$(var flow_controller) $(var controller_options) --ros-args -p silo_node:=/$(var node_name) -p target_mass_rate_kg_per_s:=$(var target_mass_rate_kg_per_s)"
      output="screen" shell="true" sigterm_timeout="15"/>
</launch>
