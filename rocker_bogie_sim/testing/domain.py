"""A ROS domain of the test run's own, with DDS discovery kept on this machine.

No rclpy here: the variables must be in place before the first rclpy context exists.
"""

from __future__ import annotations

import contextlib
import os
from typing import Iterator

from ..ros.discovery import QUICK_DISCOVERY_VARIABLE, use_quick_discovery
from .errors import HarnessError

__all__ = ["reserved_domain", "LOCALHOST_ENV", "REMOVED_ENV"]

#: Set for this process and every child it starts: discovery only reaches this host.
LOCALHOST_ENV = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
#: Removed while a domain is reserved: each would add peers beyond this host.
REMOVED_ENV = ("ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER")


@contextlib.contextmanager
def reserved_domain() -> Iterator[int]:
    """Reserve a free ``ROS_DOMAIN_ID`` (1-100) from ros-jazzy-domain-coordinator for as long
    as the block runs, and export it with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (and
    without ``ROS_STATIC_PEERS`` / ``ROS_DISCOVERY_SERVER``) to this process and every child
    process started meanwhile. Concurrent test runs on one machine get different ids. Unless
    the user configures Fast DDS, its default profile is the quick-discovery one too
    (``ros.discovery.use_quick_discovery``), so that node processes a test starts find the
    test's participant at once. The previous values of the variables are restored afterwards."""
    try:
        from domain_coordinator import domain_id
    except ImportError:
        raise HarnessError(
            "ros_domain needs the domain_coordinator package: pip install "
            "ros-jazzy-domain-coordinator, or apt install ros-jazzy-domain-coordinator"
        ) from None
    names = ("ROS_DOMAIN_ID", *LOCALHOST_ENV, *REMOVED_ENV, QUICK_DISCOVERY_VARIABLE)
    saved = {k: os.environ.get(k) for k in names}
    with domain_id() as did:
        os.environ["ROS_DOMAIN_ID"] = str(did)
        os.environ.update(LOCALHOST_ENV)
        for k in REMOVED_ENV:
            os.environ.pop(k, None)
        use_quick_discovery()
        try:
            yield did
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
