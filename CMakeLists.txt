# silo_dem as a ROS 2 package: colcon generates the message types from msg/, builds the Cargo
# binary in release and installs it with the launch files. Cargo alone ignores this file:
# `cargo build` / `cargo run` need no ROS installation.
cmake_minimum_required(VERSION 3.16)
project(silo_dem C CXX)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  msg/WallPressure.msg
  msg/DischargeRate.msg
  msg/InsertState.msg
  msg/FlowControl.msg
  DEPENDENCIES std_msgs geometry_msgs builtin_interfaces
)

# The node itself. Its target directory defaults to this package's build directory, so a
# workspace build writes nothing into the source tree; point it at an existing target/ to reuse
# a Cargo build (the colcon test does, to avoid a second full build).
set(SILO_DEM_CARGO_TARGET_DIR "${CMAKE_CURRENT_BINARY_DIR}/cargo" CACHE PATH
  "Cargo target directory for the silo-dem binary")
set(SILO_DEM_CARGO_ARGS "" CACHE STRING
  "Extra arguments to cargo build, e.g. --offline or --features ...")
find_program(CARGO_EXECUTABLE cargo HINTS "$ENV{CARGO_HOME}/bin" "$ENV{HOME}/.cargo/bin")
if(NOT CARGO_EXECUTABLE)
  message(FATAL_ERROR "silo_dem: cargo not found (install Rust, or set CARGO_EXECUTABLE)")
endif()
# The real path, so that a workspace whose src/ holds a symbolic link to a checkout builds the
# same Cargo package as `cargo build` in that checkout (and reuses its fingerprints).
get_filename_component(_silo_dem_source "${CMAKE_CURRENT_SOURCE_DIR}" REALPATH)
separate_arguments(_silo_dem_cargo_args UNIX_COMMAND "${SILO_DEM_CARGO_ARGS}")
set(_silo_dem_binary "${SILO_DEM_CARGO_TARGET_DIR}/release/silo-dem")
# Always run: Cargo itself decides whether anything changed (CMake cannot see Rust sources).
add_custom_target(silo_dem_cargo ALL
  COMMAND "${CARGO_EXECUTABLE}" build --release --locked --bin silo-dem
    --manifest-path "${_silo_dem_source}/Cargo.toml"
    --target-dir "${SILO_DEM_CARGO_TARGET_DIR}"
    ${_silo_dem_cargo_args}
  # The closed-loop flow controller (flow_control.launch.py/.xml starts it).
  COMMAND "${CARGO_EXECUTABLE}" build --release --locked --example flow_controller
    --manifest-path "${_silo_dem_source}/Cargo.toml"
    --target-dir "${SILO_DEM_CARGO_TARGET_DIR}"
    ${_silo_dem_cargo_args}
  BYPRODUCTS "${_silo_dem_binary}" "${SILO_DEM_CARGO_TARGET_DIR}/release/examples/flow_controller"
  WORKING_DIRECTORY "${_silo_dem_source}"
  COMMENT "cargo build --release (silo-dem)"
  USES_TERMINAL
  VERBATIM
)

# `ros2 run silo_dem silo-dem` looks for executables in lib/<package>/.
install(PROGRAMS "${_silo_dem_binary}" DESTINATION lib/${PROJECT_NAME})
install(PROGRAMS "${SILO_DEM_CARGO_TARGET_DIR}/release/examples/flow_controller"
  DESTINATION lib/${PROJECT_NAME})
# `ros2 launch silo_dem silo_dem.launch.py` finds launch files anywhere under share/<package>/.
install(DIRECTORY launch_config/ DESTINATION share/${PROJECT_NAME}
  PATTERN "__pycache__" EXCLUDE)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
