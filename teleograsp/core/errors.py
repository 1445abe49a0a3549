"""The project's exception hierarchy: every error teleograsp raises on purpose derives from
:class:`TeleograspError`, so callers (the web app, the benchmark) can catch one class."""

from __future__ import annotations

import importlib
from types import ModuleType


class TeleograspError(Exception):
    """Base class of every error this project raises on purpose."""


class InvalidInputError(TeleograspError, ValueError):
    """An argument had the wrong shape, dtype, range or content. The message names it."""


class UnknownObjectError(TeleograspError, KeyError):
    """An object name is not in the object library."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable.
        return str(self.args[0]) if self.args else "unknown object"


class MeshLoadError(TeleograspError):
    """A mesh file could not be loaded or is unusable (empty, not watertight where needed)."""


class UnreachableError(TeleograspError):
    """A pose is outside the arm's reach or IK did not converge; no motion was started."""


class WorkspaceViolationError(TeleograspError):
    """A target lies outside the safety workspace (box or table plane)."""


class ArmError(TeleograspError):
    """The arm (twin or real) refused a command or reported a fault."""


class NotConnectedError(ArmError):
    """An arm or camera was used before ``connect()`` or after ``disconnect()``."""


class DemoFormatError(TeleograspError):
    """A demonstration file or library folder is corrupt, foreign or of an unknown version."""


class StorageError(TeleograspError):
    """Data could not be written (a full disk, no permission); nothing partial was kept."""


class ModelWeightsError(TeleograspError):
    """Model weights are missing or do not match the network; nothing is ever downloaded."""


class ServiceUnavailableError(TeleograspError):
    """A remote service (grasp service, robot server) did not answer in time."""


def import_extra(module: str, user: str, package: str, extra: str,
                 error: type[TeleograspError] = TeleograspError) -> ModuleType:
    """``module``, imported; or ``error`` saying that ``user`` needs ``package`` and the
    teleograsp extra that installs it (``pip install 'teleograsp[extra]'``).

    Raises:
        TeleograspError: (``error``) the module is not installed.
    """
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise error(f"{user} needs {package}, which is not installed: "
                    f"pip install 'teleograsp[{extra}]'") from e
