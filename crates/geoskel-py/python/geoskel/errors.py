"""The exceptions geoskel raises, mapped from the core's typed errors.

Every one derives from :class:`GeoskelError` and from the builtin it refines, so that
``except ValueError`` keeps working. A missing file raises the builtin
:class:`FileNotFoundError`, other I/O failures :class:`OSError`.
"""

__all__ = [
    "GeoskelError",
    "ShapeError",
    "DtypeError",
    "FormatError",
    "TruncatedError",
    "ConfigError",
    "ModelError",
]


class GeoskelError(Exception):
    """Base class of geoskel's own exceptions."""


class ShapeError(GeoskelError, ValueError):
    """An array or image of the wrong shape or size (the message names both)."""


class DtypeError(GeoskelError, TypeError):
    """An array or image of the wrong element type or pixel format."""


class FormatError(GeoskelError, ValueError):
    """A file that is not what it should be: corrupt PNG or JSON, not an MCAP file, no
    depth topic, an unknown encoding, ..."""


class TruncatedError(FormatError):
    """A recording that ends early; what came before was read."""


class ConfigError(GeoskelError, ValueError):
    """A bad setting: camera intrinsics, tracker configuration, scene parameters."""


class ModelError(GeoskelError, ValueError):
    """A body model (URDF) geoskel cannot use; the message names the joint."""
