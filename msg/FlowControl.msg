# The closed-loop flow controller (examples/flow_controller.rs) at one discharge-rate sample:
# it holds a mass-flow setpoint by moving the insert (parameter insert.height_above_orifice_m).

std_msgs/Header header                  # stamp: simulation time of the rate sample
float64 setpoint_mass_kg_per_s          # target mass flow rate (kg/s)
float64 mass_kg_per_s                   # measured mass flow rate (kg/s)
float64 error_kg_per_s                  # setpoint minus measured (kg/s)
float64 command_height_above_orifice_m  # insert height last commanded (m)
float64 height_above_orifice_m          # insert height reported by the silo node (m)
float64 command_min_m                   # output limits: the height descriptor's range (m)
float64 command_max_m
bool saturated                          # the command is held at one of the limits
