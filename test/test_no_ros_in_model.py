"""The model and the senses know nothing of ROS: no rclpy, message, rosidl or bag import below
model/ or sensors/, relative imports resolved (``from ..ros import x`` is ``rocker_bogie_sim.ros``),
and importing every one of their modules loads none; bags/ imports no rclpy. The checker is shown
to fail on a module that does import ROS."""

import ast
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import rocker_bogie_sim
import rocker_bogie_sim.model as model
import rocker_bogie_sim.sensors as sensors

FORBIDDEN_PREFIXES = (
    "rclpy",
    "rosidl",
    "rosbags",
    "mcap",
    "builtin_interfaces",
    "rosgraph_msgs",
    "ament_index",
)
#: The package's own ROS side: the model and the senses import none of it.
FORBIDDEN_PACKAGES = tuple(f"rocker_bogie_sim.{p}" for p in ("ros", "nodes", "bags", "testing"))
PACKAGE_ROOT = Path(rocker_bogie_sim.__file__).parent


def _module_of(path: Path) -> str:
    """The dotted name of a source file under the package (``model/step.py`` ->
    ``rocker_bogie_sim.model.step``; an ``__init__.py`` is its package)."""
    parts = list(path.relative_to(PACKAGE_ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, module: str | None = None):
    """Every module ``path`` imports, by absolute name: relative imports resolved against
    ``module`` (the file's dotted name; by default from where it lies in the package)."""
    tree = ast.parse(path.read_text(), str(path))
    module = module or _module_of(path)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                yield node.module
                continue
            base = package.split(".")
            base = base[: len(base) - (node.level - 1)]
            target = ".".join(base + ([node.module] if node.module else []))
            yield target
            if not node.module:  # from .. import ros: the names are modules too
                for alias in node.names:
                    yield f"{target}.{alias.name}"


def ros_imports(path: Path, module: str | None = None) -> list[str]:
    """The imports of ``path`` that bring ROS in: a ROS package, a message or service package,
    or this package's ROS side (``FORBIDDEN_PACKAGES``)."""
    bad = []
    for name in _imports(path, module):
        top = name.split(".")[0]
        if (
            top.startswith(FORBIDDEN_PREFIXES)
            or top.endswith("_msgs")
            or top.endswith("_srvs")
            or name.startswith(FORBIDDEN_PACKAGES)
        ):
            bad.append(name)
    return bad


def _sources():
    for pkg in (model, sensors):
        yield from sorted(Path(pkg.__file__).parent.rglob("*.py"))


def test_model_and_sensor_sources_import_no_ros():
    files = list(_sources())
    assert len(files) >= 20
    offenders = [f"{f.relative_to(PACKAGE_ROOT)}: {name}" for f in files for name in ros_imports(f)]
    assert offenders == []


def test_the_checker_finds_ros_imports_absolute_and_relative(tmp_path):
    """A scratch module placed (by name) in model/: each way of importing ROS is caught, and
    the imports the model does make are not."""
    scratch = tmp_path / "scratch.py"
    scratch.write_text(
        "import numpy as np\n"
        "from .terrain import Terrain\n"
        "from ..sensors import camera\n"
        "from ..ros import sync\n"
        "from .. import nodes\n"
        "import rclpy.node\n"
        "from geometry_msgs.msg import Twist\n"
        "def f():\n"
        "    from ..bags.reader import BagReader\n"
    )
    found = ros_imports(scratch, "rocker_bogie_sim.model.scratch")
    assert found == [
        "rocker_bogie_sim.ros",
        "rocker_bogie_sim.nodes",
        "rclpy.node",
        "geometry_msgs.msg",
        "rocker_bogie_sim.bags.reader",
    ]
    assert "rocker_bogie_sim.model.terrain" in _imports(scratch, "rocker_bogie_sim.model.scratch")
    assert "rocker_bogie_sim.sensors" in _imports(scratch, "rocker_bogie_sim.model.scratch")


def _all_modules() -> list[str]:
    names = []
    for pkg in (model, sensors):
        names.append(pkg.__name__)
        names += [m.name for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + ".")]
    return names


@pytest.mark.slow
def test_importing_every_model_and_sensor_module_loads_no_ros_module():
    modules = _all_modules()
    assert len(modules) >= 20
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}:\n"
        "    importlib.import_module(m)\n"
        "import rocker_bogie_sim.cli\n"
        "bad = [m for m in sys.modules "
        "if m.split('.')[0] in ('rclpy', 'rosbags', 'mcap') or m.endswith('_msgs') "
        f"or m.startswith({FORBIDDEN_PACKAGES!r})]\n"
        "print(','.join(sorted(bad)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_bag_io_imports_no_rclpy():
    """bags/ is apart from ROS: rosbags and mcap, never rclpy, generated message modules or this
    package's ROS side (relative imports resolved)."""
    import rocker_bogie_sim.bags as bags

    offenders = []
    for f in sorted(Path(bags.__file__).parent.rglob("*.py")):
        for name in _imports(f):
            top = name.split(".")[0]
            if (
                top.startswith(("rclpy", "rosidl"))
                or top.endswith("_msgs")
                or top.endswith("_srvs")
                or name.startswith(tuple(p for p in FORBIDDEN_PACKAGES if not p.endswith(".bags")))
            ):
                offenders.append(f"{f.name}: {name}")
    assert offenders == []
