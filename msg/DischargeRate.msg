# Outflow through the orifice.

std_msgs/Header header            # stamp: simulation time
float64 particles_per_s           # particle flow rate (1/s)
float64 mass_kg_per_s             # mass flow rate (kg/s)
uint64 cumulative_particles       # particles discharged since t = 0
float64 cumulative_mass_kg        # mass discharged since t = 0 (kg)
uint64 particles_in_silo          # particles currently inside the silo
