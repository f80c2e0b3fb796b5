# silo-dem experiment launch_config/experiment_plan.yaml --out out/experiment
# One recirculating run over the paper's insert levels A-D at three vertex angles (12 steps,
# serpentine order: the first key varies slowest). Times are simulated seconds, per step:
# the insert moves at insert.max_translation_speed_m_per_s / max_angle_rate_deg_per_s, then
# settle_s is discarded and hold_s measured.
settle_s: 0.5
hold_s: 2.0
set:
  insert.vertex_angle_deg: 30
  insert.height_above_orifice_m: 0.04
grid:
  insert.vertex_angle_deg: [30, 60, 90]
  insert.height_above_orifice_m: [0.04, 0.06, 0.08, 0.10]
