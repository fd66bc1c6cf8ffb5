"""Where the package's data (config/ presets, msg_defs/) lives, in every way it is installed.

Looked up, in order: ``$ROCKER_BOGIE_SIM_SHARE`` (a folder holding config/ and msg_defs/),
the source tree (editable install or a checkout), the colcon/ament install prefix
(``<prefix>/share/rocker_bogie_sim``) found from this file, and every ``$AMENT_PREFIX_PATH``.
No ROS import is needed, so the numpy model can use it.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["share_dir", "config_dir"]

PACKAGE = "rocker_bogie_sim"


def _candidates() -> list[Path]:
    here = Path(__file__).resolve().parent
    out: list[Path] = []
    env = os.environ.get("ROCKER_BOGIE_SIM_SHARE")
    if env:
        out.append(Path(env))
    out.append(here.parent)  # source tree: <repo>/rocker_bogie_sim/resources.py
    # installed: <prefix>/lib/pythonX.Y/site-packages/rocker_bogie_sim/resources.py
    if len(here.parents) >= 4:
        out.append(here.parents[3] / "share" / PACKAGE)
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            out.append(Path(prefix) / "share" / PACKAGE)
    return out


def share_dir() -> Path:
    """The folder that holds ``config/`` and ``msg_defs/``."""
    for cand in _candidates():
        if (cand / "config" / "vehicles").is_dir():
            return cand
    raise FileNotFoundError(
        "rocker_bogie_sim data not found (looked for config/vehicles in "
        + ", ".join(str(c) for c in _candidates())
        + "); set ROCKER_BOGIE_SIM_SHARE"
    )


def config_dir() -> Path:
    """``share_dir()/config``: vehicle and terrain presets."""
    return share_dir() / "config"


def presets(kind: str) -> dict[str, Path]:
    """Preset name -> file, from ``config/<kind>`` (``vehicles``, ``terrains``)."""
    return {p.stem: p for p in sorted((config_dir() / kind).glob("*.yaml"))}


def preset_file(spec: str | Path, named: dict[str, Path]) -> Path | None:
    """The file of the preset named ``spec`` in ``named``, or ``spec`` itself when it is a
    readable file; None when it is neither."""
    if isinstance(spec, str) and spec in named:
        return named[spec]
    path = Path(spec)
    return path if path.is_file() else None
