"""Online swing modification (Terasawa et al., Sec. IV): the numerical core, not yet a pipeline stage.

While the swing runs, a new predicted ball position moves the racket arm's hitting pose
and the arm's part of the B-spline plan is modified so that the swing meets it:

=====================  ====================================================  ==========
module                 what it computes                                      paper
=====================  ====================================================  ==========
:mod:`.arm_chain`      numpy FK and geometric Jacobian of the racket arm,    -
                       base link (fixed at theta_h) to the sweet spot
:mod:`.hit_pose`       theta_h^ref by arm-only IK (sweet-spot position and   Eq. 16
                       face normal, closest to theta_h, joint limits),
                       Delta theta_h = theta_h^ref - theta_h
:mod:`.arm_qp`         per-joint QP on the control points active at t_c or   Eqs. 17-19
                       t_h: continuity at t_c, Delta theta_h at t_h,
                       velocity limits on the difference points; applied
                       cumulatively by :class:`.arm_qp.OnlineArmModifier`
=====================  ====================================================  ==========

Nothing is imported here, so that importing one module stays cheap (the QP imports
Clarabel or cvxpy only when its backend is built).
"""
