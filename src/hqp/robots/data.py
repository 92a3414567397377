"""Locate the files shipped by the ``example-robot-data`` distribution.

``example-robot-data`` 6.x is a cmeel wheel: it ships URDF/SRDF/mesh files
under ``<site-packages>/cmeel.prefix/share/example-robot-data/robots`` and no
Python loader. URDFs name meshes ``package://example-robot-data/robots/...``,
so Pinocchio's package directory is that prefix's ``share`` folder.
"""

from __future__ import annotations

import functools
import importlib.metadata
import os
import sysconfig
from pathlib import Path

from hqp.errors import RobotDataNotFoundError

_DISTRIBUTION = "example-robot-data"
_MARKER = ("share", "example-robot-data", "robots")

#: Environment variable that overrides the search: path of a ``share`` folder
#: containing ``example-robot-data/robots``.
ENV_VAR = "HQP_EXAMPLE_ROBOT_DATA_SHARE"


def _share_from_distribution() -> Path | None:
    try:
        dist = importlib.metadata.distribution(_DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:
        return None
    for file in dist.files or ():
        parts = file.parts
        for i in range(len(parts) - len(_MARKER) + 1):
            if tuple(parts[i : i + len(_MARKER)]) == _MARKER:
                share = Path(str(dist.locate_file(Path(*parts[: i + 1]))))
                if (share / "example-robot-data" / "robots").is_dir():
                    return share
                break
    return None


def _share_from_cmeel_prefix() -> Path | None:
    for key in ("purelib", "platlib"):
        share = Path(sysconfig.get_paths()[key]) / "cmeel.prefix" / "share"
        if (share / "example-robot-data" / "robots").is_dir():
            return share
    return None


@functools.cache
def share_dir() -> Path:
    """Return the ``share`` folder that contains ``example-robot-data/robots``.

    The folder is found, in order, from the ``HQP_EXAMPLE_ROBOT_DATA_SHARE``
    environment variable, the installed files of the ``example-robot-data``
    distribution (``importlib.metadata``), and the ``cmeel.prefix`` folder of
    the running interpreter's site-packages.

    Raises:
        RobotDataNotFoundError: If none of these holds the robot files.
    """
    override = os.environ.get(ENV_VAR)
    if override:
        share = Path(override)
        if not (share / "example-robot-data" / "robots").is_dir():
            raise RobotDataNotFoundError(
                f"{ENV_VAR}={override!r} has no example-robot-data/robots folder"
            )
        return share
    for finder in (_share_from_distribution, _share_from_cmeel_prefix):
        share = finder()
        if share is not None:
            return share
    raise RobotDataNotFoundError(
        "cannot find example-robot-data's robot files: install the "
        "'example-robot-data' wheel (pip install example-robot-data) or set "
        f"{ENV_VAR} to the share folder holding example-robot-data/robots"
    )


def robot_file(relative: str) -> Path:
    """Return the path of ``relative`` inside ``example-robot-data/robots``.

    Args:
        relative: Path below the ``robots`` folder, e.g.
            ``"panda_description/urdf/panda_collision.urdf"``.

    Raises:
        RobotDataNotFoundError: If the file does not exist.
    """
    path = share_dir() / "example-robot-data" / "robots" / relative
    if not path.is_file():
        raise RobotDataNotFoundError(f"example-robot-data has no file {relative!r} ({path})")
    return path
