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
=================  ============================================================  ==========
"""

from . import passive, state_feedback  # noqa: F401
