"""The small ``main`` every node's console script shares (the demo_nodes_py pattern): init,
build the node, spin, and on Ctrl-C, SIGTERM (rclpy's own signal handlers shut the context
down) or an external shutdown destroy the node and shut down. A bad parameter or input file
ends the process at start-up with the reason on stderr and exit status 2.

Nothing sent to a running node ends it: the executor (``GuardedExecutor``) logs an exception
raised in any callback, drops that message or request and keeps spinning (rclpy's own
executors re-raise it out of ``spin()``, which ends the process), and every service answers
a request whose callback raised (``answer_always``) instead of leaving the client waiting.

The executor also takes every message a ready subscription holds (up to ``TAKE_BATCH``) at
once: rclpy's SingleThreadedExecutor takes one per wait and rebuilds the wait set of all the
node's entities for each, which left the simulator unable to take 1 kHz of commands while it
stepped the model (docs/robustness.md).
"""

from __future__ import annotations

import signal
import sys
import time
import traceback
from typing import Callable

import rclpy
from rclpy.exceptions import InvalidHandle
from rclpy.executors import (
    ConditionReachedException,
    ExternalShutdownException,
    ShutdownException,
    SingleThreadedExecutor,
    TimeoutException,
    await_or_execute,
)
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription

from ..errors import RockerBogieError

__all__ = ["run_node", "GuardedExecutor", "answer_always"]

#: Wall seconds between two logs of the same entity's failing callback.
ERROR_LOG_PERIOD = 1.0
#: The most messages taken from one ready subscription before the executor looks again.
TAKE_BATCH = 100


class GuardedExecutor(SingleThreadedExecutor):
    """A SingleThreadedExecutor that survives its callbacks: an exception raised in one is
    logged (naming the subscription, service or timer, with the traceback the first time)
    and counted in ``callback_errors``, and spinning goes on. KeyboardInterrupt, SystemExit
    and an external shutdown still end ``spin()``."""

    def __init__(self, *, context=None) -> None:
        super().__init__(context=context)
        self.callback_errors = 0
        self._logged: dict[int, tuple[float, int]] = {}

    def spin_once(self, timeout_sec: float | None = None) -> None:
        self._spin_once_guarded(timeout_sec)

    def spin_once_until_future_complete(self, future, timeout_sec=None) -> None:
        future.add_done_callback(lambda _: self.wake())
        self._spin_once_guarded(timeout_sec, future.done)

    def _spin_once_guarded(self, timeout_sec, wait_condition=lambda: False) -> None:
        try:
            handler, entity, node = self.wait_for_ready_callbacks(timeout_sec, None, wait_condition)
        except (ShutdownException, TimeoutException, ConditionReachedException):
            return
        handler()
        exc = handler.exception()
        if exc is None:
            return
        if isinstance(exc, (ExternalShutdownException, KeyboardInterrupt, SystemExit)):
            raise exc
        self._report(exc, entity, node)

    def _take_subscription(self, sub):
        """Take what ``sub`` holds now (at most TAKE_BATCH messages) and run the callback on
        each, an exception in one not stopping the others (overrides rclpy 7.1's one-message
        take; the pinned rclpy is what it was written against)."""
        taken = []
        try:
            with sub.handle:
                while len(taken) < TAKE_BATCH:
                    msg_info = sub.handle.take_message(sub.msg_type, sub.raw)
                    if msg_info is None:
                        break
                    taken.append(msg_info)
        except InvalidHandle:  # destroyed meanwhile
            return None
        if not taken:
            return None
        with_info = getattr(sub, "_callback_type", None) is Subscription.CallbackType.WithMessageInfo

        async def _execute():
            for msg, info in taken:
                try:
                    await await_or_execute(sub.callback, *((msg, info) if with_info else (msg,)))
                except (ExternalShutdownException, KeyboardInterrupt, SystemExit):
                    raise
                except Exception as exc:  # noqa: BLE001 - logged, the next message still runs
                    self._report(exc, sub, None)

        return _execute

    def _report(self, exc: BaseException, entity, node) -> None:
        self.callback_errors += 1
        what = (
            f"subscription '{entity.topic_name}'"
            if hasattr(entity, "topic_name")
            else f"service '{entity.srv_name}'"
            if hasattr(entity, "srv_name")
            else type(entity).__name__.lower()
        )
        now = time.monotonic()
        last, suppressed = self._logged.get(id(entity), (-float("inf"), 0))
        if now - last < ERROR_LOG_PERIOD:
            self._logged[id(entity)] = (last, suppressed + 1)
            return
        self._logged[id(entity)] = (now, 0)
        detail = (
            "".join(traceback.format_exception(exc))
            if last == -float("inf")
            else f"{type(exc).__name__}: {exc}"
        )
        more = f" ({suppressed} more since the last report)" if suppressed else ""
        logger = (
            node.get_logger()
            if node is not None
            else get_logger(entity.logger_name)
            if hasattr(entity, "logger_name")
            else get_logger("executor")
        )
        logger.error(f"the callback of {what} raised; dropped it and kept running{more}: {detail}")


def answer_always(node: Node) -> None:
    """Make every service of ``node`` answer a request whose callback raised: the exception
    is logged and the default response goes back (``success`` false and the error as
    ``message`` where the response has them) instead of no response at all."""
    for srv in node.services:
        if getattr(srv.callback, "_rbs_answers", False):
            continue
        srv.callback = _answering(node, srv.srv_name, srv.srv_type, srv.callback)


def _answering(node: Node, name: str, srv_type, callback):
    def answer(request, response):
        try:
            return callback(request, response)
        except Exception as exc:  # noqa: BLE001 - any failure is answered, never raised into spin
            node.get_logger().error(
                f"service '{name}': request failed, answered with an error: {type(exc).__name__}: {exc}",
                throttle_duration_sec=ERROR_LOG_PERIOD,
            )
            out = srv_type.Response()
            if hasattr(out, "success"):
                out.success = False
            if hasattr(out, "message"):
                out.message = f"{type(exc).__name__}: {exc}"
            return out

    answer._rbs_answers = True
    return answer


def run_node(
    factory: Callable[[], Node],
    args: list[str] | None = None,
    done: Callable[[Node], bool] | None = None,
    progress: Callable[[Node], int] | None = None,
) -> int:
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
        answer_always(node)
        executor = GuardedExecutor()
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
