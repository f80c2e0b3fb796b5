<?xml version="1.0"?>
<!--
  silo-dem node with the paper's parameters.

    ros2 launch launch_config/silo_dem.launch.xml
    ros2 launch launch_config/silo_dem.launch.xml node_name:=silo_a namespace:=/plant1 \
        params_file:=my_params.yaml extra_args:="-p insert.vertex_angle_deg:=90"

  The binary is started as a plain executable (it is a Cargo build, not a colcon package):
  `silo_dem` is its path, `silo-dem` on PATH by default. SIGINT from ros2 launch stops it
  cleanly (recordings are closed).
-->
<launch>
  <arg name="silo_dem" default="silo-dem" description="path of the silo-dem executable"/>
  <arg name="params_file" default="$(dirname)/params.yaml" description="ROS 2 params file"/>
  <arg name="node_name" default="silo_dem"/>
  <arg name="namespace" default="/"/>
  <arg name="node_options" default="" description="silo-dem node options, e.g. --record run.mcap or --lock-parameters"/>
  <arg name="extra_args" default="" description="more ROS arguments, e.g. -p publish_rate_hz:=50"/>
  <executable
      cmd="$(var silo_dem) node $(var node_options) --ros-args -r __node:=$(var node_name) -r __ns:=$(var namespace) --params-file $(var params_file) $(var extra_args)"
      output="screen"
      shell="true"
      sigterm_timeout="15"/>
</launch>
