"""Child processes that die with their parent.

A node process started by ``mission`` or the test harness gets its own process group (so a
Ctrl-C in the terminal reaches the parent first, which then stops its children in order) and
must not outlive the parent when that is killed outright (SIGKILL, a test's timeout): on
Linux the kernel sends the child SIGKILL when its parent dies (``PR_SET_PDEATHSIG``).
``die_with_parent(command)`` is the command that arranges this, then becomes ``command``.
"""

from __future__ import annotations

import os
import sys

__all__ = ["die_with_parent"]

# Runs in the child before the node: ask the kernel to SIGKILL it when its parent dies, give
# up at once if that already happened, then become the node (exec keeps the setting).
_DIE_WITH_PARENT = (
    "import ctypes, os, sys\n"
    "if sys.platform.startswith('linux'):\n"
    "    ctypes.CDLL(None, use_errno=True).prctl(1, 9)\n"
    "if os.getppid() != int(sys.argv[1]):\n"
    "    os._exit(70)\n"
    "os.execvp(sys.argv[2], sys.argv[2:])\n"
)


def die_with_parent(command: list[str]) -> list[str]:
    """``command`` (its first item an executable, looked up on PATH) wrapped so that the process dies with
    this one."""
    return [sys.executable, "-c", _DIE_WITH_PARENT, str(os.getpid()), *command]
