# PyBullet validation of the offline swing (stages/validate/, docs/artefacts.md "validate.mcap").
# Run: swingopt 'stages=[validate]' inputs.offline=/path/to/offline.mcap
preset: default
friction_mu: 0.8            # floor-sole friction
time_step_s: 0.001          # 1 kHz
solver_iterations: 50
time_scale: 1.0             # 1.3 runs the same swing 30 % faster
settle_s: 0.3               # standing in the initial key pose before the swing
hold_s: 0.5                 # holding the final pose after it
feedforward: true           # inverse-dynamics torques of the plan
delay_compensation: model   # under an actuation delay d: the plan d ahead, the state d ahead from the nominal model
                            # (stages/validate/controller_model.py) | first_order (the arms' and head's q + q' d) | none
feedforward_split: cone     # their ground wrench split: cone (corner forces in friction pyramids, QP) | cop (CoP near each sole centre)
gains:                      # joint PD (stages/validate/tracking.py)
  legs: {kp: 1500.0, kd: 10.0}
  ankles: {kp: 500.0, kd: 3.0}
  torso: {kp: 2000.0, kd: 15.0}
  arms: {frequency_hz: 10.0, damping_ratio: 1.0, min_inertia_kg_m2: 0.02}   # the floor: stages/validate/tracking.py
                            # block_inertias (with delay_compensation: first_order, add max_inertia_ratio: 1.5 there)
  head: {frequency_hz: 5.0, damping_ratio: 1.0, min_inertia_kg_m2: 0.0}
stabiliser:                 # ZMP stabiliser (stages/validate/stabiliser.py)
  enabled: true
  k_com: 1.0
  k_com_velocity: 0.1
  ankle_damping: 100.0
  ankle_recovery_s: 0.5
  max_ankle_offset_rad: 0.1
  k_hip: 2.0
  hip_recovery_s: 1.0
  max_hip_offset_m: 0.03
  k_posture: 0.5
  zmp_limit_margin_m: 0.01
limits:                     # failure thresholds (stages/validate/measure.py)
  fall_height_drop_m: 0.15
  fall_tilt_deg: 30.0
  max_slip_m: 0.05
  max_slip_yaw_deg: 10.0
  zmp_tolerance_m: 0.005
  max_saturation_s: 0.05
  velocity_tolerance: 0.10
  max_overspeed_s: 0.02
  impact_window_s: 0.05     # overspeed starting within 50 ms of the ball's contact: impact_overspeed (not a failure)
  max_racket_error_m: 0.05
  max_speed_error: 0.05
  lift_threshold_m: 0.002
variants: [stabiliser_off, ball]   # extra runs shown in the report
ball:
  mass_kg: 0.057
  radius_m: 0.033
  restitution: 0.75
  speed_m_s: 10.0
  lead_time_s: 0.15
  face_half_thickness_m: 0.01
robustness:
  enabled: false
  mass_scales: [0.9, 1.1]
  friction_mus: [0.5, 0.6, 0.7, 0.9, 1.0]
  delays_s: [0.005, 0.01]
  push_forces_n: [50.0, 100.0]
  push_duration_s: 0.1
collision_scope: all        # all: every candidate pair; plan: only robot.yaml collision_pairs (Eq. 13)
stop_on_failure: true
tail_s: 0.1                 # a run goes on this long after its first failure
model_period_s: 0.01        # the PD's group inertias refreshed from the mass matrix every 10 ms
sample_rate_hz: 500.0
progress_every_s: 0.5
render: true
video: false
video_fps: 10.0
