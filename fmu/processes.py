"""Process helpers shared by the stages that run FMUs in child processes (campaign workers,
isolated commands)."""
from __future__ import annotations

import ctypes
import signal

PR_SET_PDEATHSIG = 1  # prctl option, linux/prctl.h


def die_with_parent() -> None:
    """Have Linux kill this process when its parent dies, even by SIGKILL: a child stuck in an
    FMU's endless loop must not outlive an interrupted command (no-op elsewhere)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        pass  # no prctl: not Linux
