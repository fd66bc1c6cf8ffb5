"""Child processes that die with their parent.

A node process started by ``mission`` or the test harness gets its own process group (so a
Ctrl-C in the terminal reaches the parent first, which then stops its children in order) and
must not outlive the parent when that is killed outright (SIGKILL, a test's timeout): on
Linux the kernel sends the child SIGKILL when its parent dies (``PR_SET_PDEATHSIG``).
``die_with_parent(command)`` is the command that arranges this, then becomes ``command``.

``skip_exit_collection()`` makes a process's own end quicker, once its work is saved.
"""

from __future__ import annotations

import gc
import os
import sys

__all__ = ["die_with_parent", "skip_exit_collection"]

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


def skip_exit_collection() -> None:
    """Leave every object alive now out of the garbage collections still to come (``gc.freeze``),
    the interpreter's last one at exit above all: with numba's kernels and the message types
    loaded it walks millions of objects, half a second of a node's 0.6 to 0.8 s from SIGINT to
    exit on the two-core machine. Call it last, once the process's files are closed and its
    nodes destroyed: objects in reference cycles are then freed by the operating system rather
    than by their finalizers."""
    gc.freeze()
