"""MuJoCo's warnings during a rollout: captured, attributed to paths, not printed.

MuJoCo reports an unstable simulation (``Nan, Inf or huge value in QACC at DOF 7 ...``) through
its warning callback, by default a line on stderr and ``MUJOCO_LOG.TXT``.  During
:func:`posture_mj.simulate` the engine installs :class:`CapturedWarnings` instead: the messages
are kept, a stopped path's ``end_reason`` quotes the one about its replica (indices rewritten
to the single model's), and the trajectory's metadata counts them.  The handler is
process-wide (MuJoCo has one): a handler installed before (dm_control installs one that raises)
is not called during the rollout (a Python exception inside MuJoCo's step would abort the
process) and is restored when the rollout ends, also on errors.
"""

from __future__ import annotations

import re
import threading
from typing import Any

import mujoco

_INDEX = re.compile(r"\bat (DOF|ACTUATOR) (\d+)")

#: Messages kept per rollout (the count goes on).
MAX_KEPT = 100


class CapturedWarnings:
    """Context manager collecting MuJoCo's warning messages.

    Parameters
    ----------
    nv, nu
        Degrees of freedom and actuators of one replica (one path), to attribute a message
        about ``DOF k`` / ``ACTUATOR k`` of a packed simulation to replica ``k // nv``.
    """

    def __init__(self, nv: int, nu: int) -> None:
        self.nv, self.nu = max(int(nv), 1), max(int(nu), 1)
        self.messages: list[str] = []
        self.count = 0
        self._previous: Any = None
        self._lock = threading.Lock()  # batch worker threads and lanes report concurrently

    def _handle(self, message: str) -> None:
        with self._lock:
            self.count += 1
            if len(self.messages) < MAX_KEPT:
                self.messages.append(str(message))

    def __enter__(self) -> CapturedWarnings:
        self._previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        mujoco.set_mju_user_warning(self._previous)

    def about_replica(self, replica: int) -> str | None:
        """The first message about ``replica``, with indices local to one path's model; the
        message is consumed (it quotes one path only)."""
        with self._lock:
            for k, message in enumerate(self.messages):
                found = _INDEX.search(message)
                if found is None:
                    continue
                size = self.nv if found.group(1) == "DOF" else self.nu
                index = int(found.group(2))
                if index // size == replica:
                    del self.messages[k]
                    return (message[:found.start(2)] + str(index % size)
                            + message[found.end(2):])
        return None
