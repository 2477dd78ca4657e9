# Table I of the paper: key poses [deg] (initial, hitting, final).  Run: swingopt keypose=table1
# Head and left arm are listed once in the paper (hitting pose); the swing holds them in all three poses.
pose_names: [initial, hitting, final]
held_joints: null        # null: robot.yaml held_joints (head and left arm)
weights: {}              # joint -> weight of its deviation from the table (default 1)
feet:
  from_initial_pose: true # r_L, r_R: sole xy and yaw of the initial pose, flat on z = 0
  left: {xyz: [0.0, 0.0, 0.0], yaw_deg: 0.0}
  right: {xyz: [0.0, 0.0, 0.0], yaw_deg: 0.0}
tolerance: 1.0e-10
max_iterations: 100
render: true
angles_deg:
  HEAD_JOINT0: [22.40, 22.40, 22.40]
  HEAD_JOINT1: [0.00, 0.00, 0.00]
  CHEST_JOINT0: [4.67, 6.57, 2.20]
  CHEST_JOINT1: [16.36, 21.07, 8.55]
  CHEST_JOINT2: [-11.29, 26.89, 46.42]
  RARM_JOINT0: [-2.74, 49.26, 57.58]
  RARM_JOINT1: [-51.24, 2.92, -56.24]
  RARM_JOINT2: [-49.00, -35.34, -54.50]
  RARM_JOINT3: [2.21, -30.04, 32.61]
  RARM_JOINT4: [-118.21, -105.07, -61.60]
  RARM_JOINT5: [-29.91, -103.75, -75.42]
  RARM_JOINT6: [-31.53, -55.44, 14.53]
  RARM_JOINT7: [3.22, -7.25, 25.79]
  LARM_JOINT0: [8.00, 8.00, 8.00]
  LARM_JOINT1: [0.00, 0.00, 0.00]
  LARM_JOINT2: [80.00, 80.00, 80.00]
  LARM_JOINT3: [0.00, 0.00, 0.00]
  LARM_JOINT4: [-40.00, -40.00, -40.00]
  LARM_JOINT5: [45.00, 45.00, 45.00]
  LARM_JOINT6: [0.00, 0.00, 0.00]
  LARM_JOINT7: [0.00, 0.00, 0.00]
  RLEG_JOINT0: [5.92, -9.59, -19.14]
  RLEG_JOINT1: [-17.97, -23.05, -26.16]
  RLEG_JOINT2: [-43.65, -40.30, -32.42]
  RLEG_JOINT3: [79.70, 79.15, 68.15]
  RLEG_JOINT4: [-34.99, -36.66, -15.38]
  RLEG_JOINT5: [17.36, 25.23, 27.03]
  LLEG_JOINT0: [50.00, 33.95, 25.85]
  LLEG_JOINT1: [27.60, 23.44, 20.89]
  LLEG_JOINT2: [-46.13, -54.83, -51.45]
  LLEG_JOINT3: [57.43, 76.68, 73.27]
  LLEG_JOINT4: [-10.00, -20.45, -22.24]
  LLEG_JOINT5: [-27.34, -21.93, -20.05]
