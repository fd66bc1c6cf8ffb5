"""The small ``main`` every node's console script shares (the demo_nodes_py pattern): init,
build the node, spin, and on Ctrl-C, SIGTERM (rclpy's own signal handlers shut the context
down) or an external shutdown destroy the node and shut down. A bad parameter or input file ends the process at start-up with the reason on stderr and
exit status 2."""
from __future__ import annotations

import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from ..errors import RockerBogieError

__all__ = ["run_node"]


def run_node(factory: Callable[[], Node], args: list[str] | None = None,
             done: Callable[[Node], bool] | None = None) -> int:
    """Run the node made by ``factory`` until shutdown (or until ``done(node)`` holds)."""
    rclpy.init(args=args if args is not None else sys.argv)
    node = None
    try:
        try:
            node = factory()
        except (RockerBogieError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        if done is None:
            executor.spin()
        else:
            while not done(node):
                executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
