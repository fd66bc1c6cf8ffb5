"""Quick DDS discovery for a process that starts nodes of its own (``mission``, the test
fixtures' ``reserved_domain``).

A Fast DDS participant announces itself (SPDP) five times in its first 0.5 s, then every 3 s,
and once more to each participant it discovers. ``mission`` makes its own participant and then
starts the nodes, which come up one or two seconds later; with that timing its nodes joined
its barrier about 3 s after its participant appeared, whenever they came up (docs/lockstep.md,
"Start-up and end", has the measurements). With ``config/fastdds/quick_discovery.xml`` as the
default participant profile a new participant announces itself every 0.1 s for its first 10 s,
and the nodes join as soon as they are up.

The profile sets nothing else: ``ROS_AUTOMATIC_DISCOVERY_RANGE`` still decides where the
announcements go (LOCALHOST: 127.0.0.1 only). It is used only where the user has no Fast DDS
XML of their own (``FASTRTPS_DEFAULT_PROFILES_FILE``, ``FASTDDS_DEFAULT_PROFILES_FILE``, a
``DEFAULT_FASTRTPS_PROFILES.xml`` in the working folder, ``SKIP_DEFAULT_XML_FILE``) and the
middleware is Fast DDS. It must be set before the process's first participant (Fast DDS reads
its XML once per process); the processes the caller starts afterwards inherit it.

No rclpy here.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

from ..resources import config_dir

__all__ = ["QUICK_DISCOVERY_VARIABLE", "quick_discovery_profile", "use_quick_discovery"]

#: The variable ``use_quick_discovery`` sets (Fast DDS 2.x's default XML file).
QUICK_DISCOVERY_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"

#: The middlewares that read Fast DDS XML profiles ("" or unset: the default, Fast DDS).
FAST_DDS_RMWS = ("", "rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp")
#: What says the user configures Fast DDS themselves.
USER_PROFILE_VARIABLES = (
    "FASTRTPS_DEFAULT_PROFILES_FILE",
    "FASTDDS_DEFAULT_PROFILES_FILE",
    "SKIP_DEFAULT_XML_FILE",
)
USER_PROFILE_FILE = "DEFAULT_FASTRTPS_PROFILES.xml"


def quick_discovery_profile() -> Path:
    """The packaged Fast DDS profile (``config/fastdds/quick_discovery.xml``)."""
    return config_dir() / "fastdds" / "quick_discovery.xml"


def use_quick_discovery(
    environ: MutableMapping[str, str] | None = None, cwd: Path | None = None
) -> Path | None:
    """Make ``quick_discovery_profile()`` the Fast DDS default profile in ``environ``
    (``os.environ`` by default) unless the user configures Fast DDS themselves or runs another
    middleware; returns the profile set, or None when it left the environment alone."""
    env = os.environ if environ is None else environ
    if env.get("RMW_IMPLEMENTATION", "") not in FAST_DDS_RMWS:
        return None
    if any(env.get(name) for name in USER_PROFILE_VARIABLES):
        return None
    try:
        if ((cwd or Path.cwd()) / USER_PROFILE_FILE).exists():
            return None
    except OSError:  # the working folder is gone: Fast DDS finds no file there either
        pass
    profile = quick_discovery_profile()
    if not profile.is_file():  # an install without the profile: Fast DDS's own timing
        return None
    env[QUICK_DISCOVERY_VARIABLE] = str(profile)
    return profile
