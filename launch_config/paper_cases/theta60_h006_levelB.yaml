# label: θ = 60°, level B (0.06 m) (sections 3.1 and 3.2)
insert:
  enabled: true
  vertex_angle_deg: 60.0
  height_above_orifice_m: 0.06
