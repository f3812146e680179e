"""Every failure the project expects, under one base class.

A caller (the command-line tool, a node) turns a :class:`CausalPredictError` into a one-line message
and keeps going or exits with status 2; any other exception is a bug and keeps its traceback. Each
concern has its own subclass, so a caller can catch exactly what it can handle. The ``ValueError``
bases keep ``except ValueError`` in user code working for the errors that are about bad values.
"""
from __future__ import annotations


class CausalPredictError(Exception):
    """Base of every expected failure: bad input, bad files, bad parameters."""


class UsageError(CausalPredictError, ValueError):
    """Bad command-line input."""


class ParameterError(CausalPredictError, ValueError):
    """A node parameter outside its range or choices."""


class TableError(CausalPredictError, ValueError):
    """A PointCloud2 (or other tracks message) that is not a well-formed table of the expected schema."""


class FrameError(CausalPredictError, ValueError):
    """A tracks frame that cannot be used: the predictor node rejects and counts it."""


class ModelLoadError(CausalPredictError, ValueError):
    """A model file that is missing, corrupt or incompatible with this version."""


class SceneFileError(CausalPredictError, ValueError):
    """A scenes file for ``sim run`` that is missing keys or has inconsistent shapes."""


class DatasetError(CausalPredictError, ValueError):
    """A dataset folder that is missing, incomplete or holds a different dataset."""


class ConfigError(CausalPredictError, ValueError):
    """A training config with unknown keys or bad values."""


class EffectsProcessError(CausalPredictError, RuntimeError):
    """The effects process failed to start or died."""


class DemoError(CausalPredictError, RuntimeError):
    """A node that ``causal-predict demo`` started exited early, published nothing in time or did not stop
    cleanly."""


class BagError(CausalPredictError, ValueError):
    """A bag that is missing, empty, truncated or not a bag, holds no track topic, or a type without a
    definition; or an output that cannot be written."""
