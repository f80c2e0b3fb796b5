# label: θ = 30°, insert at 0.06 m (section 3.1)
insert:
  enabled: true
  vertex_angle_deg: 30.0
  height_above_orifice_m: 0.06
