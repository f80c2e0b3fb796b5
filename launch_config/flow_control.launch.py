"""silo-dem node plus the closed-loop flow controller (examples/flow_controller.rs).

    ros2 launch silo_dem flow_control.launch.py target_mass_rate_kg_per_s:=0.12
    ros2 launch launch_config/flow_control.launch.py          # from a source checkout
    ros2 param set /flow_controller target_mass_rate_kg_per_s 0.15

Binaries, as in silo_dem.launch.py: the installed copy of this file starts its own install's
`<prefix>/lib/silo_dem/silo-dem` and `<prefix>/lib/silo_dem/flow_controller`; anywhere else
`silo-dem` from PATH and the checkout's `target/release/examples/flow_controller` (build it with
`cargo build --release --example flow_controller`). The silo node keeps its name (`node_name`,
default silo_dem, in /) and the controller is told it (`silo_node`). SIGINT stops both cleanly.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.substitutions import LaunchConfiguration


def default_executables(launch_dir):
    """(silo-dem, flow_controller) of the install tree holding launch_dir, else of the checkout."""
    share, package = os.path.split(os.path.normpath(launch_dir))
    prefix, share_name = os.path.split(share)
    lib = os.path.join(prefix, "lib", "silo_dem")
    installed = os.path.join(lib, "silo-dem")
    if (package, share_name) == ("silo_dem", "share") and os.access(installed, os.X_OK):
        return installed, os.path.join(lib, "flow_controller")
    checkout = os.path.join(os.path.dirname(os.path.normpath(launch_dir)), "target", "release",
                            "examples", "flow_controller")
    return "silo-dem", checkout


def generate_launch_description():
    here = os.path.dirname(os.path.abspath(__file__))
    silo_dem, controller = default_executables(here)
    arg = LaunchConfiguration
    declared = [
        DeclareLaunchArgument("silo_dem", default_value=silo_dem,
                              description="path of the silo-dem executable"),
        DeclareLaunchArgument("flow_controller", default_value=controller,
                              description="path of the flow_controller executable"),
        DeclareLaunchArgument("params_file", default_value=os.path.join(here, "params.yaml"),
                              description="ROS 2 params file of the silo node"),
        DeclareLaunchArgument("node_name", default_value="silo_dem"),
        DeclareLaunchArgument("target_mass_rate_kg_per_s", default_value="0.15",
                              description="the controller's setpoint (kg/s), live"),
        DeclareLaunchArgument("node_options", default_value="",
                              description="silo-dem node options, e.g. --record run.mcap"),
        DeclareLaunchArgument("controller_options", default_value="",
                              description="flow_controller options, e.g. --record flow.mcap"),
    ]
    node = ExecuteProcess(
        cmd=[arg("silo_dem"), "node", arg("node_options"), "--ros-args",
             "-r", ["__node:=", arg("node_name")], "--params-file", arg("params_file")],
        shell=True, output="screen", sigterm_timeout="15",
    )
    control = ExecuteProcess(
        cmd=[arg("flow_controller"), arg("controller_options"), "--ros-args",
             "-p", ["silo_node:=/", arg("node_name")],
             "-p", ["target_mass_rate_kg_per_s:=", arg("target_mass_rate_kg_per_s")]],
        shell=True, output="screen", sigterm_timeout="15",
    )
    return LaunchDescription(declared + [node, control])
