"""Node processes started as ``ros2 run`` starts them, and always killed.

``ros2 run rocker_bogie_sim simulator`` looks the package up in the ament index of
``AMENT_PREFIX_PATH`` and runs ``<prefix>/lib/rocker_bogie_sim/simulator``; in a venv (no
index) the same console script sits beside the Python. A child gets its own process group
and dies with the test process even when that is killed outright (Linux
``PR_SET_PDEATHSIG``); ``stop()`` sends SIGINT, then SIGKILL after a grace period.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

from ..lifetime import die_with_parent
from .errors import HarnessError

__all__ = ["node_executable", "NodeProcess"]

PACKAGE = "rocker_bogie_sim"


def node_executable(name: str) -> Path:
    """The executable ``ros2 run rocker_bogie_sim <name>`` would run: from the first
    AMENT_PREFIX_PATH prefix whose ament index lists the package (a sourced colcon install),
    else the console script beside this Python (a venv), else the one on PATH."""
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        if (Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).exists():
            exe = Path(prefix) / "lib" / PACKAGE / name
            if exe.is_file() and os.access(exe, os.X_OK):
                return exe
    beside = Path(sys.executable).parent / name
    if beside.is_file() and os.access(beside, os.X_OK):
        return beside
    found = shutil.which(name)
    if found:
        return Path(found)
    raise HarnessError(
        f"node executable '{name}' of {PACKAGE} not found: not in lib/{PACKAGE} of any "
        f"AMENT_PREFIX_PATH prefix ({os.environ.get('AMENT_PREFIX_PATH', 'unset')}), not beside "
        f"{sys.executable}, not on PATH; install the package (pip install, or colcon build and "
        "source install/setup.bash)"
    )


class NodeProcess:
    """One node executable run as a child: own process group, output to ``log`` (after a first
    line with the command), killed with the test process; ``stop()`` ends it for sure."""

    def __init__(
        self,
        executable: Path,
        args: list[str],
        log: Path,
        env: dict[str, str] | None = None,
        grace: float = 5.0,
    ):
        self.executable = Path(executable)
        self.args = list(args)
        self.log = Path(log)
        self.grace = grace
        self.command = [str(self.executable), *self.args]
        self.log.parent.mkdir(parents=True, exist_ok=True)
        with open(self.log, "wb") as out:
            out.write(("$ " + " ".join(self.command) + "\n").encode())
            out.flush()
            self.popen = subprocess.Popen(
                die_with_parent(self.command),
                stdout=out,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env=env,
                start_new_session=True,
            )

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def tail(self, chars: int = 3000) -> str:
        """The end of the child's output, for failure messages."""
        try:
            text = self.log.read_text(errors="replace")
        except OSError:
            return ""
        return text[-chars:]

    def exit_report(self) -> str:
        code = self.popen.poll()
        return (
            f"{self.executable.name} (pid {self.pid}) "
            + ("is running" if code is None else f"exited with status {code}")
            + f"; its output ({self.log}):\n{self.tail()}"
        )

    def stop(self) -> int:
        """SIGINT to the child's process group, SIGKILL after ``grace`` wall seconds; returns
        the exit status. Idempotent."""
        if self.popen.poll() is None:
            self._signal(signal.SIGINT)
            try:
                self.popen.wait(timeout=self.grace)
            except subprocess.TimeoutExpired:
                self._signal(signal.SIGKILL)
                self.popen.wait()
        return self.popen.returncode

    def _signal(self, sig: int) -> None:
        try:
            os.killpg(self.popen.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass
