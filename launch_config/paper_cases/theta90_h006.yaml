# label: θ = 90°, insert at 0.06 m (section 3.1)
insert:
  enabled: true
  vertex_angle_deg: 90.0
  height_above_orifice_m: 0.06
