# swingopt robot description: what the project needs beyond the URDF.
# A second robot is a folder like this one (robot.yaml + URDF [+ figures.yaml]) plus
# conf/robot/<name>.yaml; see docs/robots.md.
name: jaxon
urdf: jaxon.urdf
credit: "JAXON_JVRC model, JSK Laboratory, The University of Tokyo, CC BY-SA 4.0"
root_link: BODY
root_initial_xyz: [0.0, 0.0, 1.0225]   # [m], the source model's standing root height
# Soles: frame at the sole centre (z = 0 on the ground when standing), and the sole
# rectangle in that frame [m]: the footprint of the foot link's box in the figures.
soles:
  left:
    frame: LLEG_END_COORDS
    rectangle: {x: [-0.1013448, 0.132342], y: [-0.05604755, 0.07604775]}
  right:
    frame: RLEG_END_COORDS
    rectangle: {x: [-0.1013448, 0.132342], y: [-0.07604775, 0.05604755]}
# The racket is attached to this frame (the right hand's grasp frame).
hand_frame: RARM_END_COORDS
# Joints moved by the racket-arm IK and by online modification (Sec. IV).
racket_arm: [RARM_JOINT0, RARM_JOINT1, RARM_JOINT2, RARM_JOINT3, RARM_JOINT4, RARM_JOINT5, RARM_JOINT6, RARM_JOINT7]
# Joints the key-pose IK holds at their key-pose values (Table I lists head and
# left arm once: the swing holds them).
held_joints: [HEAD_JOINT0, HEAD_JOINT1, LARM_JOINT0, LARM_JOINT1, LARM_JOINT2, LARM_JOINT3, LARM_JOINT4, LARM_JOINT5, LARM_JOINT6, LARM_JOINT7]
# Self-collision pairs of Eq. 13: the racket arm's forearm against chest, torso and
# the other arm's upper arm (links); RACKET is the racket link added at assembly.
collision_pairs:
  - [RARM_LINK5, CHEST_LINK2]
  - [RARM_LINK5, CHEST_LINK1]
  - [RARM_LINK5, LARM_LINK2]
  - [RARM_LINK6, CHEST_LINK2]
  - [RARM_LINK7, CHEST_LINK2]
  - [RACKET, CHEST_LINK2]
  - [RACKET, BODY]
  # beyond the paper's pairs: the racket arm passes the held left arm in the follow-through
  # (an optimum without these pairs went 10 cm through LARM_LINK3 / LARM_LINK4). RACKET against
  # LARM_LINK5..7 (the extended swing's racket met them in PyBullet) is in conf/offline/extended.yaml's
  # extra_collision_pairs: here they made the small test problem's exchange end 4 mm short. Not here:
  # RARM_LINK3-CHEST_LINK2, whose boxes overlap by 2.85 cm in Table I's hitting pose itself
  # (the figures' bounding boxes over-approximate the upper arm and the chest there).
  - [RARM_LINK5, LARM_LINK3]
  - [RARM_LINK6, LARM_LINK3]
  - [RARM_LINK7, LARM_LINK3]
  - [RARM_LINK6, LARM_LINK4]
  - [RARM_LINK7, LARM_LINK4]
  - [RARM_LINK7, LARM_LINK5]
  - [RACKET, LARM_LINK4]
  # the held left arm against the chest and itself, and the racket arm's upper arm against the lower chest: the
  # friction-limited swing (offline=paper_cwc) went 2.2 cm into CHEST_LINK1 with LARM_LINK3 at 2.02 s (PyBullet:
  # self_collision at 1.91 s) and came within 2-3 mm of the other two
  - [LARM_LINK3, CHEST_LINK1]
  - [LARM_LINK3, CHEST_LINK2]
  - [RARM_LINK3, CHEST_LINK1]
  - [LARM_LINK5, LARM_LINK2]
groups:
  head: [HEAD_JOINT0, HEAD_JOINT1]
  torso: [CHEST_JOINT0, CHEST_JOINT1, CHEST_JOINT2]
  right_arm: [RARM_JOINT0, RARM_JOINT1, RARM_JOINT2, RARM_JOINT3, RARM_JOINT4, RARM_JOINT5, RARM_JOINT6, RARM_JOINT7]
  left_arm: [LARM_JOINT0, LARM_JOINT1, LARM_JOINT2, LARM_JOINT3, LARM_JOINT4, LARM_JOINT5, LARM_JOINT6, LARM_JOINT7]
  right_leg: [RLEG_JOINT0, RLEG_JOINT1, RLEG_JOINT2, RLEG_JOINT3, RLEG_JOINT4, RLEG_JOINT5]
  left_leg: [LLEG_JOINT0, LLEG_JOINT1, LLEG_JOINT2, LLEG_JOINT3, LLEG_JOINT4, LLEG_JOINT5]
