"""Errors and warnings raised by geotri.

Every error geotri raises on purpose is a :class:`GeotriError`; callers can
catch that one class.  Subclasses say which kind of problem it was.
"""


class GeotriError(Exception):
    """Base class of every error geotri raises on purpose."""


class InputError(GeotriError, ValueError):
    """The input is malformed: wrong shape, non-numeric, NaN/inf, bad geometry.

    The message names the offending row, layer or feature.
    """


class DegenerateInputError(GeotriError):
    """The input has no triangulation (fewer than 3 distinct points, all collinear)."""


class ValidationError(GeotriError):
    """A triangulation broke one of its invariants (see ``Triangulation.validate``)."""


class GeotriWarning(UserWarning):
    """Base class of every warning geotri issues."""
