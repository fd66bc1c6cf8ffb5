"""ament_python set-up for rocker_bogie_sim.

Console scripts land in ``lib/rocker_bogie_sim`` (see setup.cfg), where ``ros2 run`` looks;
config/, msg_defs/ and examples/ are installed into ``share/rocker_bogie_sim``; the
``pytest11`` entry point gives pytest the fixtures of ``rocker_bogie_sim.testing``.
"""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "rocker_bogie_sim"
HERE = Path(__file__).resolve().parent


def _share_tree(folder: str) -> list[tuple[str, list[str]]]:
    """Every file below ``folder`` as data_files entries that keep the sub-folders."""
    entries: dict[str, list[str]] = {}
    for path in sorted((HERE / folder).rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            rel = path.relative_to(HERE)
            entries.setdefault(f"share/{PACKAGE}/{rel.parent.as_posix()}", []).append(rel.as_posix())
    return sorted(entries.items())


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        *_share_tree("config"),
        *_share_tree("msg_defs"),
        *_share_tree("examples"),
    ],
    package_data={PACKAGE: ["data/**/*.yaml"]},
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="rocker_bogie_sim developers",
    maintainer_email="rocker-bogie-sim@example.invalid",
    description="Quasi-static rocker-bogie rover simulation (Chottiner 1992) with ROS 2 nodes.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "rocker_bogie = rocker_bogie_sim.cli:main",
            "simulator = rocker_bogie_sim.nodes.simulator:main",
            "path_planner = rocker_bogie_sim.nodes.path_planner:main",
            "traversability = rocker_bogie_sim.nodes.traversability:main",
            "mission = rocker_bogie_sim.nodes.mission:main",
            "bag_recorder = rocker_bogie_sim.nodes.bag_recorder:main",
            "bag_player = rocker_bogie_sim.nodes.bag_player:main",
            "live_view = rocker_bogie_sim.nodes.live_view:main",
        ],
        # the test harness's fixtures (ros_domain, ros_harness, rover_sim) for any project's pytest
        "pytest11": ["rocker_bogie_sim = rocker_bogie_sim.testing.plugin"],
    },
)
