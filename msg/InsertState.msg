# The inverted-cone insert as it is now and where it is heading (live reconfiguration).
# Angles are in degrees, like the parameter insert.vertex_angle_deg they follow.

std_msgs/Header header            # stamp: simulation time
float64 target_vertex_angle_deg   # requested vertex angle (deg)
float64 vertex_angle_deg          # current vertex angle (deg)
float64 target_height_above_orifice_m  # requested height of the insert above the orifice (m)
float64 height_above_orifice_m    # current height above the orifice (m)
float64 base_radius_m             # base radius of the cone (m)
bool enabled                      # the insert is present
bool moving                       # the insert is still moving towards its target
geometry_msgs/Vector3 force_n     # force the particles exert on the insert, x/y/z (N)
