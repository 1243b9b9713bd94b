"""Errors the user can act on. Each subclass carries the process exit code the CLI returns.

Messages name the file or value, say what is wrong and how to fix it.
"""
from __future__ import annotations


class Real2SimError(Exception):
    """Base class; `exit_code` is what `real2sim` exits with."""

    exit_code = 1


class InputFileError(Real2SimError):
    """A file is missing, unreadable, corrupt or of the wrong kind."""

    exit_code = 3


class DepthError(Real2SimError):
    """Depth is empty, non-finite, negative or in an implausible unit."""

    exit_code = 4


class CameraError(Real2SimError):
    """Intrinsics or extrinsics are missing, malformed or implausible."""

    exit_code = 5


class ConfigError(Real2SimError):
    """A config file or flag value is invalid."""

    exit_code = 6


class PerceptionError(Real2SimError):
    """No table plane found, or the scene cannot be segmented."""

    exit_code = 7


class GeometryError(Real2SimError):
    """Meshing or repair failed in a way with no safe fallback."""

    exit_code = 8


class SimulationError(Real2SimError):
    """MuJoCo refused to compile or load a scene."""

    exit_code = 9


class OutputError(Real2SimError):
    """The output folder exists (use --overwrite) or cannot be written."""

    exit_code = 10


class ValidationFailed(Real2SimError):
    """A scene loaded but did not pass the stability check."""

    exit_code = 11


class ModelError(Real2SimError):
    """A checkpoint is missing, corrupt or does not match the config."""

    exit_code = 12


class DataError(Real2SimError):
    """A synthetic data set folder is missing files or has the wrong version."""

    exit_code = 13


class BatchFailed(Real2SimError):
    """`real2sim batch` finished but one or more captures failed (each is in OUT/batch.csv)."""

    exit_code = 14


ALL_ERRORS = [
    InputFileError, DepthError, CameraError, ConfigError, PerceptionError, GeometryError,
    SimulationError, OutputError, ValidationFailed, ModelError, DataError, BatchFailed,
]
