"""Built-in controller plugins of posture-mj (installed as ``posture_mj_controllers``).

Each module registers its controllers with :func:`posture_mj.controllers.register` on import.

=================  ============================================================  ==========
name               law                                                           source
=================  ============================================================  ==========
``state_feedback`` full-state linear feedback ``T = -K (X - X_ref)`` plus white  Askarian &
                   noise on the paper's generalised forces                       van den
                                                                                 Bogert
                                                                                 (2)-(4)
``passive``        zero joint torques (the uncontrolled plant)                   --
``onoff_pd``       ``u = -k x' - [omega^2 + gamma c0 g + 2 c0 g0 sat(x x')] x``  Chow &
                   on theta and psi (linear feedback with on-off gain            Jacobson
                   perturbation), moments ``A u``                                (14)/(15),
                                                                                 (38)
``state_feedback`` ``state_feedback`` with one gain matrix per batch row (the     Askarian &
``_rows``          indirect approach's finite-difference batch)                  van den
                                                                                 Bogert Sec. 4
``manifold_pd``    PD on a closed chain's free coordinates with zero             Hou et al.
                   constraint force: ``F1' tau = F1' G - Kp p1 - Kd p1dot``,     (37)/(39)
                   ``J M^-1 (tau - b) + Jdot qdot = 0``
``joint_pd``       joint PD plus gravity compensation (the reference that        --
                   does not eliminate constraint forces)
=================  ============================================================  ==========
"""

from . import (  # noqa: F401
    joint_pd,
    manifold_pd,
    onoff_pd,
    passive,
    state_feedback,
    state_feedback_rows,
)
