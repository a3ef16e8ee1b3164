"""Pictures of meshes (PNG, matplotlib; an optional dependency: geotri[plot])."""
from __future__ import annotations

import os
import warnings

import numpy as np

from geotri.errors import GeotriError
from geotri.io.outputs import atomic_path, write_failure

__all__ = ["plot_mesh"]

# Past this many triangles the edges would only paint the picture black, so
# they are drawn fainter.
_DENSE_MESH = 20_000


def plot_mesh(tri, path, title=None, overwrite=False, dpi=150):
    """Save a PNG picture of a triangulation.

    Draws the edges as thin lines and, when ``tri.z`` is present, colours the
    surface by z with a colour bar.  Axes have equal aspect, so shapes look
    as they are in the CRS.

    Parameters
    ----------
    tri : Triangulation
    path : str or os.PathLike
        Output ``.png`` file, written atomically.
    title : str, optional
        First title line; the vertex and triangle counts are always added.
    overwrite : bool
        Allow replacing an existing picture.
    dpi : int
        Resolution of the 8 x 8 inch figure.

    Returns
    -------
    str
        `path`.

    Raises
    ------
    geotri.errors.InputError
        `path` exists and `overwrite` is False.
    geotri.errors.GeotriError
        matplotlib is not installed.

    Examples
    --------
    >>> import geotri
    >>> tri = geotri.delaunay([[0, 0, 1], [1, 0, 2], [0, 1, 3], [1, 1, 0]])
    >>> plot_mesh(tri, "out/square.png", title="square", overwrite=True)
    'out/square.png'
    """
    figure = _draw(tri, title, dpi)
    return save_png(figure, path, overwrite)


def save_png(figure, path, overwrite=False):
    """Save a matplotlib figure as a PNG at `path`, atomically; returns `path`."""
    path = os.fspath(path)
    with atomic_path(path, overwrite) as tmp:
        try:
            figure.savefig(tmp, format="png")
        except OSError as exc:
            raise write_failure(path, exc) from exc
    return path


def _draw(tri, title, dpi):
    figure_class, triangulation_class = _matplotlib()
    points = np.asarray(tri.points, dtype=np.float64)
    triangles = np.asarray(tri.triangles, dtype=np.int64)
    mesh = triangulation_class(points[:, 0], points[:, 1], triangles)
    figure = figure_class(figsize=(8, 8), dpi=dpi, layout="constrained")
    axes = figure.add_subplot()
    if tri.z is not None:
        surface = axes.tripcolor(mesh, np.asarray(tri.z, dtype=np.float64),
                                 shading="gouraud", cmap="terrain")
        figure.colorbar(surface, ax=axes, shrink=0.7, label="z")
    dense = len(triangles) > _DENSE_MESH
    axes.triplot(mesh, color="black", linewidth=0.1 if dense else 0.4,
                 alpha=0.35 if dense else 0.8)
    axes.set_aspect("equal")
    axes.set_title(_title(title, len(points), len(triangles)))
    axes.ticklabel_format(useOffset=False, style="plain")
    return figure


def _title(title, n_points, n_triangles):
    counts = f"{n_points:,} vertices, {n_triangles:,} triangles"
    return f"{title}\n{counts}" if title else counts


def _matplotlib():
    # Imported here so that `import geotri` stays fast and matplotlib stays
    # optional; Figure + the Agg canvas never touch pyplot's global state or
    # the user's chosen backend.
    try:
        with warnings.catch_warnings():
            # A system mpl_toolkits beside a pip matplotlib (a venv with
            # --system-site-packages, as for QGIS) warns that 3-D axes are
            # unavailable; the pictures are 2-D.
            warnings.filterwarnings("ignore", "Unable to import Axes3D")
            from matplotlib.figure import Figure
            from matplotlib.tri import Triangulation
    except ImportError:
        raise GeotriError("plotting needs matplotlib: pip install 'geotri[plot]'") from None
    return Figure, Triangulation
