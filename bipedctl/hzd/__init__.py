"""Hybrid zero dynamics (HZD) for point-foot bipeds without ankle motors.

Virtual constraints (:mod:`~bipedctl.hzd.virtual_constraints`, Bézier outputs of
:mod:`~bipedctl.hzd.bezier`), the impact map and the invariance it imposes
(:mod:`~bipedctl.hzd.impact`), the zero dynamics and their periodic orbit
(:mod:`~bipedctl.hzd.zero_dynamics`), gait files (:mod:`~bipedctl.hzd.hzd_gait`), gait
design (:mod:`~bipedctl.hzd.design`) and the Poincaré maps
(:mod:`~bipedctl.hzd.poincare`). The control law is ``bipedctl.controllers.hzd``.
Method, equations and limits: docs/hzd.md.
"""
