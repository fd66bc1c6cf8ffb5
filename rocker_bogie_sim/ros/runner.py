"""The small ``main`` every node's console script shares (the demo_nodes_py pattern): init,
build the node, spin, and on Ctrl-C, SIGTERM (rclpy's own signal handlers shut the context
down) or an external shutdown destroy the node and shut down. A bad parameter or input file
ends the process at start-up with the reason on stderr and exit status 2."""
from __future__ import annotations

import signal
import sys
import time
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ..errors import RockerBogieError

__all__ = ["run_node"]


def run_node(factory: Callable[[], Node], args: list[str] | None = None,
             done: Callable[[Node], bool] | None = None,
             progress: Callable[[Node], int] | None = None) -> int:
    """Run the node made by ``factory`` until shutdown (or until ``done(node)`` holds).

    With ``progress`` (a count that grows while the node has work, e.g. messages recorded),
    SIGINT and SIGTERM stop the node gracefully instead: the executor keeps taking what DDS
    has already delivered until the count stops growing (at most 2 s), and only then is the
    node destroyed, so a recorder loses nothing it had received.
    """
    argv = args if args is not None else sys.argv
    graceful = progress is not None
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO if graceful else None)
    stop = {"now": False}
    if graceful:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.update(now=True))
    node = None
    try:
        try:
            node = factory()
        except (RockerBogieError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        if done is None and not graceful:
            executor.spin()
        else:
            while not stop["now"] and not (done is not None and done(node)):
                executor.spin_once(timeout_sec=0.05)
            if graceful:
                deadline, last, quiet = time.monotonic() + 2.0, progress(node), 0
                while time.monotonic() < deadline and quiet < 4:
                    executor.spin_once(timeout_sec=0.05)
                    now = progress(node)
                    quiet = quiet + 1 if now == last else 0
                    last = now
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
