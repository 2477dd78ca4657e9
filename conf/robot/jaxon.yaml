# JAXON (JVRC edition) holding a tennis racket.  Run: swingopt robot=jaxon
# The racket defaults are explained in docs/racket.md.
name: jaxon
dir: null
racket:
  length: 0.685
  mass: 0.300
  head_length: 0.32
  head_width: 0.25
  handle_length: 0.20
  handle_radius: 0.0145
  frame_thickness: 0.02
  grip_offset: 0.09
  sweet_spot_from_butt: 0.50
  handle_mass: 0.10
racket_mount:
  grip_xyz: [0.0, 0.0, 0.0]
  grip_rpy_deg: [180.0, 0.0, 0.0]
