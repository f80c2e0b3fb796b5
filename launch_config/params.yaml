# The paper's configuration as ROS 2 parameters of silo-dem node (standard params-file format).
#
#   silo-dem node --ros-args --params-file launch_config/params.yaml
#   ros2 launch launch_config/silo_dem.launch.xml
#
# `/**` applies to the node under any name and namespace; a section `/plant1/silo_a:` would
# apply to that node only. Several files may be given (later ones win) and `-p key:=value`
# wins over every file. Keys marked live in `silo-dem config --keys` can be changed while the
# node runs (ros2 param set /silo_dem insert.vertex_angle_deg 90.0); the others are read-only.
# The paper cases (insert angle and level) are configuration files in paper_cases/ (--config).
/**:
  ros__parameters:
    use_sim_time: false
    silo:
      geometry: planar
      width_m: 0.4
      height_m: 0.7
      hopper_angle_deg: 30.0
      outlet_width_m: 0.08
      depth_m: 0.0
    insert:
      enabled: true
      vertex_angle_deg: 60.0
      base_radius_m: 0.04
      height_above_orifice_m: 0.06
      apex: up
      max_translation_speed_m_per_s: 0.02
      max_angle_rate_deg_per_s: 20.0
    particles:
      count: 4000
      diameters_m:
      - 0.006
      - 0.0075
      density_kg_m3: 1033.0
      size_scale: 1.0
    contact:
      model: linear
      particle_particle:
        normal_stiffness_n_per_m: 28322.0
        normal_damping: 130.48
        normal_damping_unit: per_s
        tangential_stiffness_n_per_m: 25740.0
        tangential_damping_ratio: 0.0
        friction: 0.33
        rolling_friction: 0.0
        youngs_modulus_pa: 5000000.0
        poisson_ratio: 0.3
        restitution: 0.9
      particle_wall:
        normal_stiffness_n_per_m: 56645.0
        normal_damping: 139.62
        normal_damping_unit: per_s
        tangential_stiffness_n_per_m: 45314.0
        tangential_damping_ratio: 0.0
        friction: 0.35
        rolling_friction: 0.0
        youngs_modulus_pa: 5000000.0
        poisson_ratio: 0.3
        restitution: 0.9
      hertz_reference_speed_m_per_s: 2.0
    time_step_s: 5.2711e-6
    gravity_m_per_s2: 9.81
    solver:
      skin_fraction: 0.25
      max_overlap_fraction: 0.5
      threads: 0
    fill:
      settle_kinetic_energy_j: 1e-7
      min_settle_time_s: 0.3
      max_settle_time_s: 4.0
      settle_window_s: 0.1
      settle_height_tolerance: 0.001
      settle_wall_force_tolerance: 0.02
      settle_damping_per_s: 10.0
      colour_layers: 8
      cache_dir: target/silo-dem-fills
    discharge:
      recirculate: true   # the node runs a steady flow until stopped (the paper's run empties the silo)
      removal_depth_m: 0.05
      rate_window_s: 0.5
    pressure:
      segments: 10
      sectors: 1
      bin_segments: 14
    measure:
      grid_cell_m: 0.02
      low_speed_fraction: 0.1
      output_interval_s: 0.05
    seed: 1
    publish_rate_hz: 20.0
    real_time_factor: 0.0
    paused: false
    lock_parameters: false
    lifecycle: false
    shm:
      enabled: true
      publish_every_steps: 190
