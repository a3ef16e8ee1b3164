"""Choices shared by the library and the command line.

This module imports nothing, so that ``geotri --help`` can list the choices
without loading numpy, numba or the kernels.
"""

#: The rules that choose one z where several values meet (``geotri.tin``).
CROSSING_RULES = ("min", "max", "mean", "first", "last", "error")

#: The interpolation methods of a TIN (``geotri.tin.Tin.interpolate``).
METHODS = ("linear", "natural", "cubic")
