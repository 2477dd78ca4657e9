# @package _global_
# A longer, heavier racket (ITF maximum length 0.7366 m).  Run: swingopt experiment=long_racket
robot:
  racket:
    length: 0.72
    mass: 0.33
