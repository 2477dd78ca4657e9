# Project copy of the JAXON_JVRC figures (swingopt robots/jaxon/figures.yaml).
# Copied verbatim from the figures that accompany the swingopt project, with one
# section added at the end (paper_velocity_limits). robots/jaxon/jaxon.urdf is
# generated from this file: python -m swingopt.robots.urdf_builder robots/jaxon
# Licence: CC BY-SA 4.0, see LICENSE and NOTICE.md in this folder.
#
# JAXON humanoid: kinematic, inertial and geometric figures.
#
# Source: the public JAXON_JVRC robot model (JSK Laboratory, The University of
# Tokyo), files jvrc_models/JAXON_JVRC/JAXON_JVRCmain.wrl and
# jvrc_models/JAXON_JVRC/bounding_box/*.wrl, and the joint-name / end-coords
# table hrpsys_choreonoid_tutorials/models/jaxon_jvrc.yaml, in the repository
# start-jsk/rtmros_choreonoid (commit 17b6edf358dc5fcef3ae7132074035ee3368f443).
# JAXON_JVRC is the JVRC edition of the life-sized humanoid JAXON that the
# paper used; its joint layout, names and limits match the paper's Table I.
#
# Licence of the source model: Creative Commons Attribution-ShareAlike 4.0
# (CC BY-SA 4.0). A robot description built from these figures must credit
# "JAXON_JVRC model, JSK Laboratory, The University of Tokyo, CC BY-SA 4.0"
# and be distributed under CC BY-SA 4.0 (a LICENSE/NOTICE file beside it).
#
# Conventions (as in the source model):
# - metres, kilograms, radians, rad/s; z up, x forward, y left.
# - every joint frame is parallel to its parent's (no rotation) unless an
#   origin_rotation_axis_angle is given; origin_xyz is in the parent link frame.
# - link com and inertia are in the link frame; inertia about the centre of mass.
# - boxes: the source model's per-link bounding boxes (centre in link frame, full
#   edge lengths), a collision/visual stand-in for the meshes.
# - velocity: the source model's |joint velocity| limit. The paper's Table I uses
#   4.0 rad/s for head, torso and arms and 9.0 rad/s for the legs; use the paper's.
# - peak_torque = gear_ratio * torque_constant * current_limit (N m): the motor
#   driver's current limit seen at the joint, not a continuous rating.
# - rotor_inertia is the motor rotor's; reflected at the joint it is
#   rotor_inertia * gear_ratio^2 (the armature), about 0.4-1.5 kg m^2 here.
# - fixed_in_this_project: the finger joints and the head's laser-scanner joint,
#   which the swing does not move; keep their links as fixed children so the
#   mass is kept.
# - total_mass_kg counts every link below.
robot: JAXON (JVRC edition)
root_link: BODY
root_initial_xyz: [0.0, 0.0, 1.0225]
total_mass_kg: 112.913
joints:
- name: CHEST_JOINT0
  parent: BODY
  child: CHEST_LINK0
  origin_xyz: [0.006, 0.0, 0.128]
  axis: [1.0, 0.0, 0.0]
  lower: -0.198551
  upper: 0.198551
  velocity: 4.0
  gear_ratio: 384.0
  torque_constant: 0.0205
  current_limit: 100.0
  rotor_inertia: 7.0e-06
  peak_torque: 787.2
  paper_name: torso waist-r
- name: CHEST_JOINT1
  parent: CHEST_LINK0
  child: CHEST_LINK1
  origin_xyz: [0.0, 0.0, 0.025]
  axis: [0.0, 1.0, 0.0]
  lower: -0.03490658504
  upper: 0.6108652381980153
  velocity: 4.0
  gear_ratio: 384.0
  torque_constant: 0.0205
  current_limit: 100.0
  rotor_inertia: 7.0e-06
  peak_torque: 787.2
  paper_name: torso waist-p
- name: CHEST_JOINT2
  parent: CHEST_LINK1
  child: CHEST_LINK2
  origin_xyz: [0.0, 0.0, 0.3085]
  axis: [0.0, 0.0, 1.0]
  lower: -1.0566
  upper: 1.0566
  velocity: 4.0
  gear_ratio: 384.0
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 393.6
  paper_name: torso waist-y
- name: HEAD_JOINT0
  parent: CHEST_LINK2
  child: HEAD_LINK0
  origin_xyz: [-0.015, 0.0, 0.0835]
  axis: [0.0, 0.0, 1.0]
  lower: -0.5759586531581288
  upper: 0.5410520681182421
  velocity: 4.0
  gear_ratio: 460.8
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 472.3
  paper_name: head neck-y
- name: HEAD_JOINT1
  parent: HEAD_LINK0
  child: HEAD_LINK1
  origin_xyz: [0.0, 0.0, 0.102]
  axis: [0.0, 1.0, 0.0]
  lower: -0.5759586531581288
  upper: 0.698132
  velocity: 4.0
  gear_ratio: 460.8
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 472.3
  paper_name: head neck-p
- name: LARM_JOINT0
  parent: CHEST_LINK2
  child: LARM_LINK0
  origin_xyz: [0.0, 0.0875, 0.0]
  axis: [0.0, 0.0, 1.0]
  lower: -1.4208
  upper: 0.144751
  velocity: 4.0
  gear_ratio: 460.8
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 472.3
  paper_name: left arm collar-y
- name: LARM_JOINT1
  parent: LARM_LINK0
  child: LARM_LINK1
  origin_xyz: [0.0, 0.07275, 0.0]
  axis: [0.0, 1.0, 0.0]
  lower: -3.14159
  upper: 3.14159
  velocity: 4.0
  gear_ratio: 460.8
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 472.3
  paper_name: left arm shoulder-p
- name: LARM_JOINT2
  parent: LARM_LINK1
  child: LARM_LINK2
  origin_xyz: [0.0, 0.057, 0.0]
  axis: [1.0, 0.0, 0.0]
  lower: 0.0
  upper: 3.14159
  velocity: 4.0
  gear_ratio: 460.8
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 472.3
  paper_name: left arm shoulder-r
- name: LARM_JOINT3
  parent: LARM_LINK2
  child: LARM_LINK3
  origin_xyz: [0.0, 0.0, -0.1965]
  axis: [0.0, 0.0, 1.0]
  lower: -3.14159
  upper: 3.14159
  velocity: 4.0
  gear_ratio: 460.8
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 472.3
  paper_name: left arm shoulder-y
- name: LARM_JOINT4
  parent: LARM_LINK3
  child: LARM_LINK4
  origin_xyz: [0.0, 0.0, -0.126]
  axis: [0.0, 1.0, 0.0]
  lower: -2.19006
  upper: 1.0472
  velocity: 4.0
  gear_ratio: 460.8
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 472.3
  paper_name: left arm elbow-p
- name: LARM_JOINT5
  parent: LARM_LINK4
  child: LARM_LINK5
  origin_xyz: [0.0, 0.0, -0.1275]
  axis: [0.0, 0.0, 1.0]
  lower: -3.14159
  upper: 3.14159
  velocity: 4.0
  gear_ratio: 460.8
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 472.3
  paper_name: left arm wrist-y
- name: LARM_JOINT6
  parent: LARM_LINK5
  child: LARM_LINK6
  origin_xyz: [0.0, 0.0, -0.146]
  axis: [1.0, 0.0, 0.0]
  lower: -1.54494
  upper: 1.5708
  velocity: 4.0
  gear_ratio: 460.8
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 472.3
  paper_name: left arm wrist-r
- name: LARM_JOINT7
  parent: LARM_LINK6
  child: LARM_LINK7
  origin_xyz: [0.0, 0.0, -0.04]
  axis: [0.0, 1.0, 0.0]
  lower: -1.413716694115407
  upper: 1.0471975511965976
  velocity: 4.0
  gear_ratio: 463.68
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 475.3
  paper_name: left arm wrist-p
- name: RARM_JOINT0
  parent: CHEST_LINK2
  child: RARM_LINK0
  origin_xyz: [0.0, -0.0875, 0.0]
  axis: [0.0, 0.0, 1.0]
  lower: -0.144751
  upper: 1.4208
  velocity: 4.0
  gear_ratio: 460.8
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 472.3
  paper_name: right arm collar-y
- name: RARM_JOINT1
  parent: RARM_LINK0
  child: RARM_LINK1
  origin_xyz: [0.0, -0.07275, 0.0]
  axis: [0.0, 1.0, 0.0]
  lower: -3.14159
  upper: 3.14159
  velocity: 4.0
  gear_ratio: 460.8
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 472.3
  paper_name: right arm shoulder-p
- name: RARM_JOINT2
  parent: RARM_LINK1
  child: RARM_LINK2
  origin_xyz: [0.0, -0.057, 0.0]
  axis: [1.0, 0.0, 0.0]
  lower: -3.14159
  upper: -0.2762
  velocity: 4.0
  gear_ratio: 460.8
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 472.3
  paper_name: right arm shoulder-r
- name: RARM_JOINT3
  parent: RARM_LINK2
  child: RARM_LINK3
  origin_xyz: [0.0, 0.0, -0.1965]
  axis: [0.0, 0.0, 1.0]
  lower: -3.14159
  upper: 3.14159
  velocity: 4.0
  gear_ratio: 460.8
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 472.3
  paper_name: right arm shoulder-y
- name: RARM_JOINT4
  parent: RARM_LINK3
  child: RARM_LINK4
  origin_xyz: [0.0, 0.0, -0.126]
  axis: [0.0, 1.0, 0.0]
  lower: -2.19006
  upper: 1.0472
  velocity: 4.0
  gear_ratio: 460.8
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 472.3
  paper_name: right arm elbow-p
- name: RARM_JOINT5
  parent: RARM_LINK4
  child: RARM_LINK5
  origin_xyz: [0.0, 0.0, -0.1275]
  axis: [0.0, 0.0, 1.0]
  lower: -3.14159
  upper: 3.14159
  velocity: 4.0
  gear_ratio: 460.8
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 472.3
  paper_name: right arm wrist-y
- name: RARM_JOINT6
  parent: RARM_LINK5
  child: RARM_LINK6
  origin_xyz: [0.0, 0.0, -0.146]
  axis: [1.0, 0.0, 0.0]
  lower: -1.5708
  upper: 1.54494
  velocity: 4.0
  gear_ratio: 460.8
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 472.3
  paper_name: right arm wrist-r
- name: RARM_JOINT7
  parent: RARM_LINK6
  child: RARM_LINK7
  origin_xyz: [0.0, 0.0, -0.04]
  axis: [0.0, 1.0, 0.0]
  lower: -1.413716694115407
  upper: 1.0471975511965976
  velocity: 4.0
  gear_ratio: 463.68
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 475.3
  paper_name: right arm wrist-p
- name: LLEG_JOINT0
  parent: BODY
  child: LLEG_LINK0
  origin_xyz: [0.0, 0.1, 0.0095]
  axis: [0.0, 0.0, 1.0]
  lower: -1.0972
  upper: 1.02662
  velocity: 17.0
  gear_ratio: 240.0
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 246.0
  paper_name: left leg crotch-y
- name: LLEG_JOINT1
  parent: LLEG_LINK0
  child: LLEG_LINK1
  origin_xyz: [0.0, 0.0, -0.122]
  axis: [1.0, 0.0, 0.0]
  lower: -0.523599
  upper: 0.725029
  velocity: 17.0
  gear_ratio: 384.0
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 393.6
  paper_name: left leg crotch-r
- name: LLEG_JOINT2
  parent: LLEG_LINK1
  child: LLEG_LINK2
  origin_xyz: [0.0, 0.0, -0.01]
  axis: [0.0, 1.0, 0.0]
  lower: -2.11843
  upper: 0.785398
  velocity: 17.0
  gear_ratio: 240.0
  torque_constant: 0.0205
  current_limit: 100.0
  rotor_inertia: 7.0e-06
  peak_torque: 492.0
  paper_name: left leg crotch-p
- name: LLEG_JOINT3
  parent: LLEG_LINK2
  child: LLEG_LINK3
  origin_xyz: [0.0, 0.0, -0.38]
  axis: [0.0, 1.0, 0.0]
  lower: 0.0
  upper: 2.77419
  velocity: 17.0
  gear_ratio: 240.0
  torque_constant: 0.0205
  current_limit: 100.0
  rotor_inertia: 7.0e-06
  peak_torque: 492.0
  paper_name: left leg knee-p
- name: LLEG_JOINT4
  parent: LLEG_LINK3
  child: LLEG_LINK4
  origin_xyz: [0.0, 0.0, -0.38]
  axis: [0.0, 1.0, 0.0]
  lower: -1.38564
  upper: 1.47343
  velocity: 17.0
  gear_ratio: 288.0
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 295.2
  paper_name: left leg ankle-p
- name: LLEG_JOINT5
  parent: LLEG_LINK4
  child: LLEG_LINK5
  origin_xyz: [0.0, 0.0, -0.04]
  axis: [1.0, 0.0, 0.0]
  lower: -1.0472
  upper: 1.0472
  velocity: 17.0
  gear_ratio: 241.5
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 247.5
  paper_name: left leg ankle-r
- name: RLEG_JOINT0
  parent: BODY
  child: RLEG_LINK0
  origin_xyz: [0.0, -0.1, 0.0095]
  axis: [0.0, 0.0, 1.0]
  lower: -1.02662
  upper: 1.0972
  velocity: 17.0
  gear_ratio: 240.0
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 246.0
  paper_name: right leg crotch-y
- name: RLEG_JOINT1
  parent: RLEG_LINK0
  child: RLEG_LINK1
  origin_xyz: [0.0, 0.0, -0.122]
  axis: [1.0, 0.0, 0.0]
  lower: -0.725029
  upper: 0.523599
  velocity: 17.0
  gear_ratio: 384.0
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 393.6
  paper_name: right leg crotch-r
- name: RLEG_JOINT2
  parent: RLEG_LINK1
  child: RLEG_LINK2
  origin_xyz: [0.0, 0.0, -0.01]
  axis: [0.0, 1.0, 0.0]
  lower: -2.11843
  upper: 0.785398
  velocity: 17.0
  gear_ratio: 240.0
  torque_constant: 0.0205
  current_limit: 100.0
  rotor_inertia: 7.0e-06
  peak_torque: 492.0
  paper_name: right leg crotch-p
- name: RLEG_JOINT3
  parent: RLEG_LINK2
  child: RLEG_LINK3
  origin_xyz: [0.0, 0.0, -0.38]
  axis: [0.0, 1.0, 0.0]
  lower: 0.0
  upper: 2.77419
  velocity: 17.0
  gear_ratio: 240.0
  torque_constant: 0.0205
  current_limit: 100.0
  rotor_inertia: 7.0e-06
  peak_torque: 492.0
  paper_name: right leg knee-p
- name: RLEG_JOINT4
  parent: RLEG_LINK3
  child: RLEG_LINK4
  origin_xyz: [0.0, 0.0, -0.38]
  axis: [0.0, 1.0, 0.0]
  lower: -1.38564
  upper: 1.47343
  velocity: 17.0
  gear_ratio: 288.0
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 295.2
  paper_name: right leg ankle-p
- name: RLEG_JOINT5
  parent: RLEG_LINK4
  child: RLEG_LINK5
  origin_xyz: [0.0, 0.0, -0.04]
  axis: [1.0, 0.0, 0.0]
  lower: -1.0472
  upper: 1.0472
  velocity: 17.0
  gear_ratio: 241.5
  torque_constant: 0.0205
  current_limit: 50.0
  rotor_inertia: 7.0e-06
  peak_torque: 247.5
  paper_name: right leg ankle-r
fixed_in_this_project:
- name: motor_joint
  parent: HEAD_LINK1
  child: RANGE_LINK
  origin_xyz: [0.0559, 0.0, 0.14425]
  axis: [1.0, 0.0, 0.0]
  lower: null
  upper: null
  velocity: 4.0
  gear_ratio: 1.0
  torque_constant: null
  current_limit: 50.0
  rotor_inertia: 0.8
- name: LARM_F_JOINT0
  parent: LARM_LINK7
  child: LARM_FINGER0
  origin_xyz: [0.0, -0.06, -0.1725]
  origin_rotation_axis_angle: [-0.7071067811865475, 0.0, 0.7071067811865475, 3.141592653589793]
  axis: [0.0, 0.0, 1.0]
  lower: -1.396263401595463
  upper: 0.6108652381980151
  velocity: 4.0
  gear_ratio: 1.0
  torque_constant: null
  current_limit: 20.0
  rotor_inertia: 0.4
- name: LARM_F_JOINT1
  parent: LARM_LINK7
  child: LARM_FINGER1
  origin_xyz: [0.0, 0.06, -0.1725]
  origin_rotation_axis_angle: [-0.7071067811865475, 0.0, 0.7071067811865475, 3.141592653589793]
  axis: [0.0, 0.0, 1.0]
  lower: -0.6108652381980151
  upper: 1.396263401595463
  velocity: 4.0
  gear_ratio: 1.0
  torque_constant: null
  current_limit: 20.0
  rotor_inertia: 0.4
- name: RARM_F_JOINT0
  parent: RARM_LINK7
  child: RARM_FINGER0
  origin_xyz: [0.0, 0.06, -0.1725]
  origin_rotation_axis_angle: [0.0, 1.0, 0.0, 1.5707963267948966]
  axis: [0.0, 0.0, 1.0]
  lower: -1.396263401595463
  upper: 0.6108652381980151
  velocity: 4.0
  gear_ratio: 1.0
  torque_constant: null
  current_limit: 20.0
  rotor_inertia: 0.4
- name: RARM_F_JOINT1
  parent: RARM_LINK7
  child: RARM_FINGER1
  origin_xyz: [0.0, -0.06, -0.1725]
  origin_rotation_axis_angle: [0.0, 1.0, 0.0, 1.5707963267948966]
  axis: [0.0, 0.0, 1.0]
  lower: -0.6108652381980151
  upper: 1.396263401595463
  velocity: 4.0
  gear_ratio: 1.0
  torque_constant: null
  current_limit: 20.0
  rotor_inertia: 0.4
links:
- name: BODY
  mass: 17.38
  com: [-0.071, -0.00069, -0.053]
  inertia: {ixx: 0.229835, ixy: 0.00171, ixz: 0.135708, iyy: 0.535336, iyz: 0.000616, izz: 0.549159}
  boxes:
  - center: [-0.07425, -6.8e-05, 0.00525]
    size: [0.364236, 0.3524138, 0.366268]
- name: CHEST_LINK0
  mass: 0.866
  com: [-0.0084, 0.00137, 0.01359]
  inertia: {ixx: 0.00125384, ixy: 0.0, ixz: 0.0, iyy: 0.00123407, iyz: 0.0, izz: 0.000677392}
  boxes:
  - center: [-0.00325, -0.00125, 0.025]
    size: [0.067564, 0.070612, 0.11684]
- name: CHEST_LINK1
  mass: 8.007
  com: [-0.004, 0.011, 0.054]
  inertia: {ixx: 0.186526, ixy: 0.003889, ixz: -0.039414, iyy: 0.418012, iyz: 0.001281, izz: 0.477668}
  boxes:
  - center: [-0.0790374, 0.0, 0.034]
    size: [0.3626319, 0.382016, 0.211328]
- name: CHEST_LINK2
  mass: 21.0
  com: [-0.075, -0.013, -0.052]
  inertia: {ixx: 0.510746, ixy: 0.005161, ixz: 0.143334, iyy: 1.09582, iyz: 0.004687, izz: 1.02505}
  boxes:
  - center: [-0.061432, 0.0, 0.0095]
    size: [0.5010261, 0.382016, 0.389128]
- name: HEAD_LINK0
  mass: 1.086
  com: [-0.01227, 3.0e-05, 0.03231]
  inertia: {ixx: 0.0031, ixy: 0.0, ixz: 0.0, iyy: 0.0035, iyz: 0.0, izz: 0.00119}
  boxes:
  - center: [-0.0089108, 0.0, 0.04825]
    size: [0.0973515, 0.09144, 0.14986]
- name: HEAD_LINK1
  mass: 4.274
  com: [0.042, 0.004, 0.058]
  inertia: {ixx: 0.035683, ixy: 0.000877, ixz: -0.003172, iyy: 0.040037, iyz: 0.000652, izz: 0.035345}
  boxes:
  - center: [-0.000975, 0.0004172, 0.0763]
    size: [0.2366772, 0.1408428, 0.2292096]
- name: RANGE_LINK
  mass: 0.4
  com: [0.03, 0.0, 0.0]
  inertia: {ixx: 0.00024, ixy: 0.0, ixz: 0.0, iyy: 0.00024, iyz: 0.0, izz: 0.00024}
  boxes:
  - center: [0.03, 0.0, 0.0025]
    size: [0.062, 0.062, 0.087]
- name: LARM_LINK0
  mass: 1.048
  com: [-0.01745, 0.00887, -0.00015]
  inertia: {ixx: 0.0029762, ixy: 0.0, ixz: 0.0, iyy: 0.00235085, iyz: 0.0, izz: 0.00355486}
  boxes:
  - center: [-0.0179691, 0.008, 6.0e-07]
    size: [0.115758, 0.131572, 0.079246]
- name: LARM_LINK1
  mass: 0.298
  com: [0.00011, 0.01799, 0.00288]
  inertia: {ixx: 0.000412035, ixy: 0.0, ixz: 0.0, iyy: 0.000251611, iyz: 0.0, izz: 0.000376771}
  boxes:
  - center: [0.0, 0.03725, 0.0055]
    size: [0.068034, 0.080772, 0.090424]
- name: LARM_LINK2
  mass: 2.168
  com: [0.00845, 0.00671, -0.0881]
  inertia: {ixx: 0.0127408, ixy: 0.0, ixz: 0.0, iyy: 0.0133751, iyz: 0.0, izz: 0.00460362}
  boxes:
  - center: [0.0004172, 0.0027341, -0.08]
    size: [0.1408428, 0.1224604, 0.236728]
- name: LARM_LINK3
  mass: 1.315
  com: [0.01393, 4.0e-05, -0.07574]
  inertia: {ixx: 0.00451716, ixy: 0.0, ixz: 0.0, iyy: 0.0055237, iyz: 0.0, izz: 0.00217053}
  boxes:
  - center: [0.0, 0.0001578, -0.0615]
    size: [0.124968, 0.1403549, 0.205232]
- name: LARM_LINK4
  mass: 2.641
  com: [3.0e-05, 0.00551, -0.0426]
  inertia: {ixx: 0.00665559, ixy: 0.0, ixz: 0.0, iyy: 0.00598857, iyz: 0.0, izz: 0.00288237}
  boxes:
  - center: [-0.0025, -0.0029874, -0.0355082]
    size: [0.122936, 0.1229751, 0.1869272]
- name: LARM_LINK5
  mass: 1.305
  com: [0.01271, 2.0e-05, -0.08415]
  inertia: {ixx: 0.00533939, ixy: 0.0, ixz: 0.0, iyy: 0.00624028, iyz: 0.0, izz: 0.00205604}
  boxes:
  - center: [0.0005, -4.21e-05, -0.071469]
    size: [0.139192, 0.1248825, 0.225489]
- name: LARM_LINK6
  mass: 0.505
  com: [0.00013, 0.01427, 0.00188]
  inertia: {ixx: 0.000901789, ixy: 0.0, ixz: 0.0, iyy: 0.000626727, iyz: 0.0, izz: 0.000593753}
  boxes:
  - center: [0.0, -0.0182655, -0.0187785]
    size: [0.0589227, 0.1003106, 0.1020441]
- name: LARM_LINK7
  mass: 4.757
  com: [0.0, 0.0, -0.085]
  inertia: {ixx: 0.020752, ixy: -1.29859e-06, ixz: 8.02988e-06, iyy: 0.0198, iyz: 0.000501, izz: 0.013089}
  boxes:
  - center: [0.0, -0.0033, -0.023]
    size: [0.081, 0.1046, 0.119]
  - center: [0.0, 0.0, -0.135]
    size: [0.06, 0.09, 0.105]
  - center: [0.0, 0.043, -0.176]
    size: [0.06, 0.03, 0.06]
    rotation_axis_angle: [1.0, 0.0, 0.0, 0.88]
  - center: [0.0, -0.043, -0.176]
    size: [0.06, 0.03, 0.06]
    rotation_axis_angle: [1.0, 0.0, 0.0, -0.88]
- name: LARM_FINGER0
  mass: 0.15
  com: [0.077, 0.0138, 0.0]
  inertia: {ixx: 4.450495e-05, ixy: 0.000156, ixz: 0.0, iyy: 0.001245, iyz: 0.0, izz: 0.00128}
  boxes: []
- name: LARM_FINGER1
  mass: 0.3
  com: [0.077, 0.0138, 0.0]
  inertia: {ixx: 4.450495e-05, ixy: 0.000156, ixz: 0.0, iyy: 0.001245, iyz: 0.0, izz: 0.00128}
  boxes: []
- name: RARM_LINK0
  mass: 1.048
  com: [-0.01745, -0.00887, -0.00015]
  inertia: {ixx: 0.0029762, ixy: 0.0, ixz: 0.0, iyy: 0.00235085, iyz: 0.0, izz: 0.00355486}
  boxes:
  - center: [-0.0179691, -0.008, 6.0e-07]
    size: [0.115758, 0.131572, 0.079246]
- name: RARM_LINK1
  mass: 0.298
  com: [0.00011, -0.01799, 0.00288]
  inertia: {ixx: 0.000412035, ixy: 0.0, ixz: 0.0, iyy: 0.000251611, iyz: 0.0, izz: 0.000376771}
  boxes:
  - center: [0.0, -0.03725, 0.0055]
    size: [0.068034, 0.080772, 0.090424]
- name: RARM_LINK2
  mass: 2.168
  com: [0.00845, -0.00671, -0.0881]
  inertia: {ixx: 0.0127408, ixy: 0.0, ixz: 0.0, iyy: 0.0133751, iyz: 0.0, izz: 0.00460362}
  boxes:
  - center: [0.0004172, -0.0027341, -0.08]
    size: [0.1408428, 0.1224604, 0.236728]
- name: RARM_LINK3
  mass: 1.315
  com: [0.01393, -4.0e-05, -0.07574]
  inertia: {ixx: 0.00451716, ixy: 0.0, ixz: 0.0, iyy: 0.0055237, iyz: 0.0, izz: 0.00217053}
  boxes:
  - center: [0.0, -0.0001578, -0.0615]
    size: [0.124968, 0.1403549, 0.205232]
- name: RARM_LINK4
  mass: 2.641
  com: [3.0e-05, -0.00551, -0.0426]
  inertia: {ixx: 0.00665559, ixy: 0.0, ixz: 0.0, iyy: 0.00598857, iyz: 0.0, izz: 0.00288237}
  boxes:
  - center: [-0.0025, 0.0029874, -0.0355082]
    size: [0.122936, 0.1229751, 0.1869272]
- name: RARM_LINK5
  mass: 1.305
  com: [0.01271, -2.0e-05, -0.08415]
  inertia: {ixx: 0.00533939, ixy: 0.0, ixz: 0.0, iyy: 0.00624028, iyz: 0.0, izz: 0.00205604}
  boxes:
  - center: [0.0005, 4.21e-05, -0.071469]
    size: [0.139192, 0.1248825, 0.225489]
- name: RARM_LINK6
  mass: 0.505
  com: [0.00013, -0.01427, 0.00188]
  inertia: {ixx: 0.000901789, ixy: 0.0, ixz: 0.0, iyy: 0.000626727, iyz: 0.0, izz: 0.000593753}
  boxes:
  - center: [0.0, 0.0182655, -0.0187785]
    size: [0.0589227, 0.1003106, 0.1020441]
- name: RARM_LINK7
  mass: 4.757
  com: [0.0, 0.0, -0.085]
  inertia: {ixx: 0.020752, ixy: 1.29859e-06, ixz: -8.02988e-06, iyy: 0.0198, iyz: -0.000501, izz: 0.013089}
  boxes:
  - center: [0.0, 0.0033, -0.023]
    size: [0.081, 0.1046, 0.119]
  - center: [0.0, 0.0, -0.135]
    size: [0.06, 0.09, 0.105]
  - center: [0.0, 0.043, -0.176]
    size: [0.06, 0.03, 0.06]
    rotation_axis_angle: [1.0, 0.0, 0.0, 0.88]
  - center: [0.0, -0.043, -0.176]
    size: [0.06, 0.03, 0.06]
    rotation_axis_angle: [1.0, 0.0, 0.0, -0.88]
- name: RARM_FINGER0
  mass: 0.15
  com: [0.077, 0.0138, 0.0]
  inertia: {ixx: 4.450495e-05, ixy: 0.000156, ixz: 0.0, iyy: 0.001245, iyz: 0.0, izz: 0.00128}
  boxes: []
- name: RARM_FINGER1
  mass: 0.3
  com: [0.077, 0.0138, 0.0]
  inertia: {ixx: 4.450495e-05, ixy: 0.000156, ixz: 0.0, iyy: 0.001245, iyz: 0.0, izz: 0.00128}
  boxes: []
- name: LLEG_LINK0
  mass: 2.915
  com: [-0.02299, -0.00588, -0.07031]
  inertia: {ixx: 0.00999808, ixy: -1.99354e-06, ixz: 7.22147e-07, iyy: 0.00999559, iyz: 3.13302e-06, izz: 0.00999172}
  boxes:
  - center: [-0.0072485, -0.0089492, -0.079494]
    size: [0.1600185, 0.1634731, 0.1777878]
- name: LLEG_LINK1
  mass: 1.199
  com: [-0.00441, 0.00696, -0.00694]
  inertia: {ixx: 0.00299879, ixy: 0.0, ixz: 0.0, iyy: 0.00179963, iyz: 0.0, izz: 0.00343603}
  boxes:
  - center: [0.0, -0.00025, -0.0075]
    size: [0.06096, 0.075692, 0.06604]
- name: LLEG_LINK2
  mass: 5.783
  com: [0.00658, 0.03431, -0.18864]
  inertia: {ixx: 0.109779, ixy: 0.0002015, ixz: 0.00500356, iyy: 0.109973, iyz: -0.00331032, izz: 0.0103577}
  boxes:
  - center: [0.0168916, 0.0228406, -0.190122]
    size: [0.1511638, 0.1849006, 0.502668]
- name: LLEG_LINK3
  mass: 3.156
  com: [0.0176, 0.01611, -0.17992]
  inertia: {ixx: 0.0592962, ixy: 0.0, ixz: 0.0, iyy: 0.0592638, iyz: 0.0, izz: 0.00799027}
  boxes:
  - center: [0.0183768, 0.0081306, -0.1882488]
    size: [0.1247176, 0.1262495, 0.4637922]
- name: LLEG_LINK4
  mass: 0.836
  com: [-0.00769, 0.00203, -0.00714]
  inertia: {ixx: 0.0014428, ixy: 0.0, ixz: 0.0, iyy: 0.001606, iyz: 0.0, izz: 0.00150135}
  boxes:
  - center: [-0.0123375, -0.00275, -0.0149514]
    size: [0.100457, 0.086868, 0.1091959]
- name: LLEG_LINK5
  mass: 1.574
  com: [0.00129, -7.0e-05, -0.07425]
  inertia: {ixx: 0.00284031, ixy: 3.3e-06, ixz: -5.559e-05, iyy: 0.00418291, iyz: -2.18e-06, izz: 0.0041364}
  boxes:
  - center: [0.0154986, 0.0100001, -0.03175]
    size: [0.2336868, 0.1320953, 0.138684]
- name: RLEG_LINK0
  mass: 2.915
  com: [-0.02299, 0.00588, -0.07031]
  inertia: {ixx: 0.00999808, ixy: -1.99354e-06, ixz: -7.22147e-07, iyy: 0.00999559, iyz: -3.13302e-06, izz: 0.00999172}
  boxes:
  - center: [-0.0072485, 0.0089492, -0.079494]
    size: [0.1600185, 0.1634731, 0.1777878]
- name: RLEG_LINK1
  mass: 1.199
  com: [-0.00441, -0.00696, -0.00694]
  inertia: {ixx: 0.00299879, ixy: 0.0, ixz: 0.0, iyy: 0.00179963, iyz: 0.0, izz: 0.00343603}
  boxes:
  - center: [0.0, 0.00025, -0.0075]
    size: [0.06096, 0.075692, 0.06604]
- name: RLEG_LINK2
  mass: 5.783
  com: [0.00658, -0.03431, -0.18864]
  inertia: {ixx: 0.109779, ixy: -0.0002015, ixz: 0.00500356, iyy: 0.109973, iyz: 0.00331032, izz: 0.0103577}
  boxes:
  - center: [0.0168916, -0.0228406, -0.190122]
    size: [0.1511638, 0.1849006, 0.502668]
- name: RLEG_LINK3
  mass: 3.156
  com: [0.0176, -0.01611, -0.17992]
  inertia: {ixx: 0.0592962, ixy: 0.0, ixz: 0.0, iyy: 0.0592638, iyz: 0.0, izz: 0.00799027}
  boxes:
  - center: [0.0183768, -0.0081306, -0.1882488]
    size: [0.1247176, 0.1262495, 0.4637922]
- name: RLEG_LINK4
  mass: 0.836
  com: [-0.00769, -0.00203, -0.00714]
  inertia: {ixx: 0.0014428, ixy: 0.0, ixz: 0.0, iyy: 0.001606, iyz: 0.0, izz: 0.00150135}
  boxes:
  - center: [-0.0123375, 0.00275, -0.0149514]
    size: [0.100457, 0.086868, 0.1091959]
- name: RLEG_LINK5
  mass: 1.574
  com: [0.00129, 7.0e-05, -0.07425]
  inertia: {ixx: 0.00284031, ixy: 3.3e-06, ixz: -5.559e-05, iyy: 0.00418291, iyz: -2.18e-06, izz: 0.0041364}
  boxes:
  - center: [0.0154986, -0.0100001, -0.03175]
    size: [0.2336868, 0.1320953, 0.138684]
frames:
  RARM_END_COORDS:
    parent: RARM_LINK7
    xyz: [0, 0, -0.217]
    rotation_axis_angle_deg: [0, 1, 0, 90]
    note: hand grasp frame
  LARM_END_COORDS:
    parent: LARM_LINK7
    xyz: [0, 0, -0.217]
    rotation_axis_angle_deg: [0, 1, 0, 90]
    note: hand grasp frame
  RLEG_END_COORDS:
    parent: RLEG_LINK5
    xyz: [0, 0, -0.1]
    note: sole centre, on the ground plane when standing
  LLEG_END_COORDS:
    parent: LLEG_LINK5
    xyz: [0, 0, -0.1]
    note: sole centre, on the ground plane when standing
  HEAD_END_COORDS:
    parent: HEAD_LINK1
    xyz: [0.1, 0.0, 0.1]
    rotation_axis_angle_deg: [0, 1, 0, 90]
sensors:
- name: gsensor
  type: AccelerationSensor
  parent: BODY
  xyz: [0.0, 0.0, 0.0]
  rotation_axis_angle: [0.707107, 0.0, -0.707107, 3.14159]
- name: gyrometer
  type: Gyro
  parent: BODY
  xyz: [0.0, 0.0, 0.0]
  rotation_axis_angle: [0.707107, 0.0, -0.707107, 3.14159]
- name: lhsensor
  type: ForceSensor
  parent: LARM_LINK7
  xyz: [0.0, 0.0, -0.076]
  rotation_axis_angle: [0.0, 1.0, 0.0, 3.14159]
- name: rhsensor
  type: ForceSensor
  parent: RARM_LINK7
  xyz: [0.0, 0.0, -0.076]
  rotation_axis_angle: [1.0, 0.0, 0.0, 3.14159]
- name: lfsensor
  type: ForceSensor
  parent: LLEG_LINK5
  xyz: [0.0, 0.0, -0.0825]
  rotation_axis_angle: [0.0, 1.0, 0.0, 3.14159]
- name: rfsensor
  type: ForceSensor
  parent: RLEG_LINK5
  xyz: [0.0, 0.0, -0.0825]
  rotation_axis_angle: [1.0, 0.0, 0.0, 3.14159]

# Added by swingopt: the paper's Table I velocity limits [rad/s], by joint-name
# prefix. They replace the source model's |joint velocity| (17 rad/s for the legs)
# in the generated URDF, as the paper's optimisation used them.
paper_velocity_limits:
  HEAD_: 4.0
  CHEST_: 4.0
  RARM_: 4.0
  LARM_: 4.0
  RLEG_: 9.0
  LLEG_: 9.0
