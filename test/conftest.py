"""Test-session set-up that no one can forget: DDS on loopback, a ROS domain of our own.

Every process a test starts inherits these variables. The domain id comes from
ros-jazzy-domain-coordinator, which hands each concurrent test run on this machine a free id.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session", autouse=True)
def ros_domain_id():
    """A coordinated, free ROS_DOMAIN_ID for the whole session, exported to child processes."""
    try:
        from domain_coordinator import domain_id
    except ImportError:  # pragma: no cover - the pinned requirements install it
        os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
        yield int(os.environ["ROS_DOMAIN_ID"])
        return
    with domain_id() as did:
        os.environ["ROS_DOMAIN_ID"] = str(did)
        yield did


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def venv_bin() -> Path:
    return Path(sys.executable).parent
