"""Where the package's data files are: ``config/`` (URDF, scenarios, node parameter YAML) and ``launch/``.

One lookup for the whole package, :func:`share_directory`:

- run from a source checkout (the folder above this package holds the ``package.xml`` of
  ``peakforce_ros``, as in ``pip install -e .`` or ``colcon build --symlink-install``): that checkout,
  so edits to ``config/`` take effect without a rebuild;
- installed (``colcon build`` without ``--symlink-install``, a binary package): the package's share
  directory ``<prefix>/share/peakforce_ros`` from the ament index, through
  ``ament_index_python.get_package_share_directory``.

``ament_index_python`` is a plain Python package (it reads the index files under
``AMENT_PREFIX_PATH``; no ROS middleware). It is an optional import, made only when the package is
not run from a checkout, so the layers below ``ros`` (``robot``, ``cm_planner``) stay free of ROS.
"""

from __future__ import annotations

from pathlib import Path

PACKAGE = "peakforce_ros"


def _checkout_root() -> Path | None:
    """The source checkout this module runs from, or None when it runs from an install."""
    root = Path(__file__).resolve().parents[1]
    manifest = root / "package.xml"
    if manifest.is_file() and f"<name>{PACKAGE}</name>" in manifest.read_text(errors="replace"):
        return root
    return None


def share_directory() -> Path:
    """The folder holding ``config/`` and ``launch/``: the source checkout, else ``share/peakforce_ros``.

    Raises InvalidRequestError when neither exists (not run from a checkout, and the ament index on
    ``AMENT_PREFIX_PATH`` has no ``peakforce_ros``: source the install's ``setup.bash``).
    """
    root = _checkout_root()
    if root is not None:
        return root
    from peakforce_ros.errors import InvalidRequestError

    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError as exc:
        raise InvalidRequestError(
            f"{PACKAGE} is not run from a source checkout and ament_index_python is not installed ({exc}): "
            "cannot find its data files"
        ) from exc
    try:
        return Path(get_package_share_directory(PACKAGE))
    except (PackageNotFoundError, LookupError, OSError, ValueError) as exc:
        raise InvalidRequestError(
            f"{PACKAGE} is not run from a source checkout and the ament index has no {PACKAGE} ({exc}); "
            "source the install's setup.bash"
        ) from exc


def data_file(*parts: str) -> Path:
    """A path under :func:`share_directory`, e.g. ``data_file("config", "urdf", "two_link.urdf")``."""
    return share_directory().joinpath(*parts)
