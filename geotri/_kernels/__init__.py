"""Compiled kernels: numba functions on flat arrays, no objects, no I/O.

Only geotri's public modules import from here.
"""
