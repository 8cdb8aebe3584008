"""Find the shipped models and sample bags a relative path in a params file names, from any
directory: the working directory, the installed package's share/adnode_ros, the source checkout
(or a node's ``models_dir``)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from adnode_ros.node_support.parameters import origin
from adnode_ros.settings import SettingsError, setting

PACKAGE = "adnode_ros"
#: The checkout's root when running from the source tree (an editable install): models/ and
#: bags/ live there (this file is src/adnode_ros/adnode_ros/node_support/model_location.py).
SOURCE_ROOT = Path(__file__).resolve().parents[4]
#: The folder that relative model paths of the shipped params files start with.
MODELS_FOLDER = "models"


@dataclass(frozen=True)
class ModelLocation:
    """Where a node finds ``model_path`` (see :func:`resolve_shipped_path`)."""

    models_dir: str = setting(
        "", "folder of the checkpoints: a relative model_path 'models/<robot>/<kind>' is "
        "looked up as <models_dir>/<robot>/<kind>; empty = the working directory, then the "
        "package's share/adnode_ros (colcon installs the shipped models there), then the "
        "source checkout")


def package_share() -> Path | None:
    """share/adnode_ros of the installed package (ament index), or None where there is no
    ament index (PyPI wheels without AMENT_PREFIX_PATH) or the package is not in it."""
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(PACKAGE))
    except (ImportError, LookupError, ValueError, OSError):
        return None


def shipped_path_candidates(path: str | Path, base_dir: str = "",
                            base_folder: str = MODELS_FOLDER) -> list[Path]:
    """Where ``path`` from a params file may be, in the order :func:`resolve_shipped_path`
    tries them."""
    rel = Path(os.path.expanduser(str(path)))
    if rel.is_absolute():
        return [rel]
    if base_dir:
        parts = rel.parts
        inner = Path(*parts[1:]) if len(parts) > 1 and parts[0] == base_folder else rel
        return [Path(os.path.expanduser(base_dir)) / inner]
    out = [Path.cwd() / rel]
    share = package_share()
    if share is not None:
        out.append(share / rel)
    out.append(SOURCE_ROOT / rel)
    return out


def find_shipped_path(path: str | Path, base_dir: str = "",
                      base_folder: str = MODELS_FOLDER) -> Path | None:
    """The first existing place :func:`resolve_shipped_path` tries, or None."""
    return next((c for c in shipped_path_candidates(path, base_dir, base_folder)
                 if c.exists()), None)


def resolve_shipped_path(path: str | Path, what: str, base_dir: str = "",
                         base_folder: str = MODELS_FOLDER) -> Path:
    """The existing file or folder a params file's ``path`` names.

    An absolute path is taken as it is. With ``base_dir`` (a node's ``models_dir``) a relative
    path is looked up there, without its leading ``base_folder`` (``models/diffdrive/adnode_p2``
    → ``<base_dir>/diffdrive/adnode_p2``). Otherwise a relative path is tried against the
    working directory (the repository root, as before), the package's share/adnode_ros (where
    colcon installs the shipped models and sample bags), and the source checkout. SettingsError
    naming ``what`` and every place tried when none exists."""
    found = find_shipped_path(path, base_dir, base_folder)
    if found is not None:
        return found
    candidates = shipped_path_candidates(path, base_dir, base_folder)
    tried = ", ".join(str(c) for c in dict.fromkeys(candidates))
    raise SettingsError(f"{what} {str(path)!r} not found (looked in {tried})")


def node_checkpoint(node, model_path: str, location: ModelLocation) -> Path:
    """The checkpoint directory a node's ``model_path`` names (:func:`resolve_shipped_path`);
    SettingsError naming the node, the params file it came from and every place tried."""
    if not model_path:
        raise SettingsError(f"node {node.get_name()}: parameter 'model_path' is empty; name a "
                            "checkpoint directory (models/<robot>/<kind>)")
    return resolve_shipped_path(model_path, f"{origin(node, ['model_path', 'models_dir'])}node "
                                f"{node.get_name()}: model_path", location.models_dir)
