# Normal pressure on the segments of both hopper walls, averaged over one output window.
# Segment 0 is s1 (at the outlet), the last one is at the hopper-bin junction.
# All arrays have one entry per segment.

std_msgs/Header header            # stamp: simulation time at the end of the window
float64[] segment_centre_m        # segment centres along the wall from the outlet edge (m)
float64[] left_pressure_pa        # normal pressure on the left wall (Pa)
float64[] right_pressure_pa       # normal pressure on the right wall (Pa)
float64[] left_normal_force_n     # normal force on each left segment (N)
float64[] right_normal_force_n    # normal force on each right segment (N)
float64 window_s                  # length of the averaging window, simulated time (s)
