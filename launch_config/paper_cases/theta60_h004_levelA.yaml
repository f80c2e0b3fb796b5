# label: θ = 60°, level A (0.04 m) (section 3.2)
insert:
  enabled: true
  vertex_angle_deg: 60.0
  height_above_orifice_m: 0.04
