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


# -- pub/sub harness (../shared/GUIDE.md): own context, isolated domain, bounded waits ------------

import itertools
import time

_ns_counter = itertools.count()


class Harness:
    """One rclpy context and executor for a test; nodes made here are destroyed at teardown."""

    def __init__(self, domain_id: int):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.nodes = []
        self.namespace = f"t{os.getpid()}_{next(_ns_counter)}"

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def node(self, name: str):
        import rclpy

        return self.add(rclpy.create_node(name, context=self.ctx, namespace=self.namespace))

    def kw(self, **params):
        """Constructor keywords for a node under test: this context, this namespace, parameters."""
        from rclpy.parameter import Parameter

        return {"context": self.ctx, "namespace": self.namespace,
                "parameter_overrides": [Parameter(k, value=v) for k, v in params.items()]}

    def spin_until(self, predicate, timeout: float = 20.0) -> bool:
        """Spin in short slices until ``predicate()`` holds or ``timeout`` wall seconds pass."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)
            if predicate():
                return True
        return bool(predicate())

    def close(self) -> None:
        for n in self.nodes:
            self.executor.remove_node(n)
            n.destroy_node()
        self.executor.shutdown()
        self.ctx.try_shutdown()


@pytest.fixture
def harness(ros_domain_id):
    h = Harness(ros_domain_id)
    try:
        yield h
    finally:
        h.close()


@pytest.fixture(scope="session")
def install_tree(tmp_path_factory):
    """The package built by colcon into a temporary workspace (from a copy of the sources)."""
    import shutil
    import subprocess

    colcon = Path(sys.executable).parent / "colcon"
    assert colcon.exists(), "colcon-core is in requirements.txt"
    ws = tmp_path_factory.mktemp("colcon_ws")
    src = ws / "src" / "rocker_bogie_sim"
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(".venv", ".git", "build", "install", "log",
                                                             "__pycache__", "*.egg-info", ".pytest_cache"))
    env = dict(os.environ, PATH=f"{colcon.parent}{os.pathsep}{os.environ['PATH']}")
    out = subprocess.run([str(colcon), "build", "--base-paths", str(ws / "src"), "--build-base", str(ws / "build"),
                          "--install-base", str(ws / "install")], cwd=ws, capture_output=True, text=True,
                         timeout=300, env=env)
    assert out.returncode == 0, out.stdout + out.stderr
    return ws
