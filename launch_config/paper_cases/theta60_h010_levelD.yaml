# label: θ = 60°, level D (0.10 m) (section 3.2)
insert:
  enabled: true
  vertex_angle_deg: 60.0
  height_above_orifice_m: 0.10
