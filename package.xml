<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>silo_dem</name>
  <version>0.1.0</version>
  <description>
    DEM simulator of granular silo discharge with an inverted-cone insert, as a ROS 2
    co-simulation node (silo-dem node). Interfaces: silo_dem/msg/WallPressure,
    silo_dem/msg/DischargeRate and silo_dem/msg/InsertState (msg/), plus the standard
    rosgraph_msgs/Clock, rcl_interfaces parameter services and events, diagnostic_msgs and
    the simulation_interfaces services (StepSimulation, GetSimulationState,
    SetSimulationState, ResetSimulation, GetSimulatorFeatures). The node itself is a Cargo
    build (pure Rust DDS) and needs no ROS installation; this manifest names the package and
    its interface dependencies for ROS 2 tooling (generating the msg types with colcon also
    needs a CMakeLists.txt calling rosidl_generate_interfaces on msg/*.msg).
  </description>
  <maintainer email="silo-dem@example.com">silo-dem maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>rcl_interfaces</depend>
  <depend>diagnostic_msgs</depend>
  <depend>simulation_interfaces</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_xml</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
