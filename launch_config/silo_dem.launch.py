"""silo-dem node with the paper's parameters.

    ros2 launch launch_config/silo_dem.launch.py
    ros2 launch launch_config/silo_dem.launch.py node_name:=silo_a namespace:=/plant1 \
        params_file:=my_params.yaml extra_args:="-p insert.vertex_angle_deg:=90"

The binary is started as a plain executable (a Cargo build, not a colcon package): `silo_dem`
is its path, `silo-dem` on PATH by default. SIGINT from ros2 launch stops it cleanly
(recordings are closed).
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.substitutions import LaunchConfiguration


def generate_launch_description():
    here = os.path.dirname(os.path.abspath(__file__))
    arg = LaunchConfiguration
    declared = [
        DeclareLaunchArgument("silo_dem", default_value="silo-dem",
                              description="path of the silo-dem executable"),
        DeclareLaunchArgument("params_file", default_value=os.path.join(here, "params.yaml"),
                              description="ROS 2 params file"),
        DeclareLaunchArgument("node_name", default_value="silo_dem"),
        DeclareLaunchArgument("namespace", default_value="/"),
        DeclareLaunchArgument("node_options", default_value="",
                              description="silo-dem node options, e.g. --record run.mcap"),
        DeclareLaunchArgument("extra_args", default_value="",
                              description="more ROS arguments, e.g. -p publish_rate_hz:=50"),
    ]
    node = ExecuteProcess(
        cmd=[
            arg("silo_dem"), "node", arg("node_options"),
            "--ros-args",
            "-r", ["__node:=", arg("node_name")],
            "-r", ["__ns:=", arg("namespace")],
            "--params-file", arg("params_file"),
            arg("extra_args"),
        ],
        # One shell-like command line, so empty options and multi-word extra_args split as typed.
        shell=True,
        output="screen",
        sigterm_timeout="15",
    )
    return LaunchDescription(declared + [node])
