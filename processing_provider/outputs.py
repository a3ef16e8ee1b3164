"""Output files checked before any work, written aside, moved into place on success.

QGIS opens a file sink on its final path, replacing what was there, the
moment ``parameterAsSink`` is called, and the algorithms write MESH and
RASTER files themselves.  A run that then failed or was canceled used to
leave a destroyed, half-written or locked file (a GeoPackage and its
``-journal``).  Here every file output is staged by the library's output set
(:mod:`geotri.io.outputs`, as for the ``geotri`` command): written into a
temporary folder next to its destination (``.NAME.geotri-HOST-PID-XXXXXXXX.tmp``),
under its own name (so a GeoPackage's table is named as usual).
:meth:`Outputs.commit` moves all of them into place once the whole run has
succeeded, putting the replaced files back if one cannot be moved;
:meth:`Outputs.discard` deletes them.  The temporaries of a QGIS that was
killed are removed by the next run that writes into their folder.

Only plain file paths are staged.  ``memory:``/``TEMPORARY_OUTPUT`` sinks and
provider URIs (``ogr:dbname=… table=…``, ``postgres:…``) go to QGIS as given.
"""
import os
import re

from qgis.core import (QgsProcessingException, QgsProcessingOutputLayerDefinition,
                       QgsProcessingParameterFeatureSink, QgsProcessingParameterFeatureSource,
                       QgsProcessingParameterFileDestination,
                       QgsProcessingParameterMultipleLayers,
                       QgsProcessingParameterRasterDestination, QgsProperty,
                       QgsProviderRegistry)

from . import bridge


def plain_path(value):
    """The file path of a destination value, or None (memory, temporary, a URI, unset)."""
    if isinstance(value, QgsProcessingOutputLayerDefinition):
        if value.sink.propertyType() != QgsProperty.StaticProperty:
            return None
        value = value.sink.staticValue()
    if not isinstance(value, str) or value in ("", "TEMPORARY_OUTPUT"):
        return None
    # QGIS reads "<provider>:<uri>" (memory:, ogr:…, postgres:…) with a prefix of
    # 3 or more characters; a drive letter ("C:") is not one.
    if re.match(r"^[^/\\]{3,}?:", value):
        return None
    return value


def _final_file(definition, path):
    """Where QGIS will put ``path``: with the default extension when it has none."""
    path = os.path.abspath(path)
    if not os.path.splitext(path)[1]:
        path += "." + definition.defaultFileExtension()
    return path


def _same_file_key(path):
    return os.path.normcase(os.path.realpath(path))


class Outputs:
    """The file outputs of one run of ``alg`` with ``parameters``."""

    def __init__(self, alg, parameters, context):
        self.alg, self.parameters, self.context = alg, parameters, context
        self.files = None       # the geotri.io output set, made at the first staged file
        self.sinks = []         # StagedSink, closed before the files move
        self.renamed = {}       # staged path or id -> final one

    # --- before any work ------------------------------------------------------

    def check(self):
        """Refuse clashing, unwritable or misnamed outputs before any work starts."""
        seen = {}
        for definition in self.alg.destinationParameterDefinitions():
            name = definition.name()
            path = plain_path(self.parameters.get(name))
            if path is None:
                continue
            path = _final_file(definition, path)
            key = _same_file_key(path)
            if key in seen:
                raise QgsProcessingException(
                    f"{seen[key]} and {name} name the same file {path}: choose another "
                    "name for one of them")
            seen[key] = name
            _check_writable(name, path)
            _check_extension(definition, name, path)
        for name, path in self._input_files():
            other = seen.get(_same_file_key(path))
            if other is not None:
                raise QgsProcessingException(
                    f"{other} would overwrite the input {name} ({path}): write it to "
                    "another file")

    def _input_files(self):
        """(parameter name, file path) of every input layer read from a file."""
        registry = QgsProviderRegistry.instance()
        for definition in self.alg.parameterDefinitions():
            name = definition.name()
            if self.parameters.get(name) in (None, "", []):
                continue
            if isinstance(definition, QgsProcessingParameterFeatureSource):
                layers = [self.alg.parameterAsVectorLayer(self.parameters, name, self.context)]
            elif isinstance(definition, QgsProcessingParameterMultipleLayers):
                layers = self.alg.parameterAsLayerList(self.parameters, name, self.context)
            else:
                continue
            for layer in layers or []:
                if layer is None:
                    continue
                path = registry.decodeUri(layer.providerType(), layer.source()).get("path")
                if path:
                    yield name, path

    # --- while writing ----------------------------------------------------------

    def staged_file(self, path):
        """A path in the staging folder to write ``path`` to; moved there on commit."""
        # geotri.io.outputs needs no GDAL binding (geotri.io loads its modules lazily).
        from geotri.io.outputs import SHAPEFILE_PARTS, OutputSet
        final = os.path.abspath(path)
        if self.files is None:
            self.files = OutputSet()
        shapefile = os.path.splitext(final)[1].lower() == ".shp"
        # QGIS replaces what it writes to: every output overwrites.  Whatever
        # the format, all the files QGIS writes move (an .asc's .prj, a .tab's
        # .dat ...); the stale parts of an old shapefile are set aside.
        staged = self.files.stage(final, overwrite=True, every_file=True,
                                  parts=SHAPEFILE_PARTS if shapefile else ())
        self.renamed[staged] = final
        return staged

    def sink(self, create, parameters, name, *args, **kwargs):
        """``create(parameters, name, …)`` (QGIS's parameterAsSink) on a staged path.

        Returns ``(sink, destination id)`` with the final destination's id.
        """
        path = plain_path(parameters.get(name))
        if path is None:
            return create(parameters, name, *args, **kwargs)
        staged = self.staged_file(path)
        value = parameters[name]
        definition = QgsProcessingOutputLayerDefinition(value) \
            if isinstance(value, QgsProcessingOutputLayerDefinition) else \
            QgsProcessingOutputLayerDefinition(staged)
        definition.sink = QgsProperty.fromValue(staged)
        sink, staged_id = create(dict(parameters, **{name: definition}), name, *args, **kwargs)
        final_id = staged_id.replace(os.path.dirname(staged),
                                     os.path.dirname(self.renamed[staged]), 1)
        self.renamed[staged_id] = final_id
        self._load_on_completion_as(staged_id, final_id)
        if sink is None:
            return None, final_id
        staged_sink = StagedSink(sink)
        self.sinks.append(staged_sink)
        return staged_sink, final_id

    def _load_on_completion_as(self, staged_id, final_id):
        """The dialog's "open output file" loads the final file, not the staged one."""
        layers = self.context.layersToLoadOnCompletion()
        if staged_id in layers:
            details = layers.pop(staged_id)
            self.context.setLayersToLoadOnCompletion(layers)
            self.context.addLayerToLoadOnCompletion(final_id, details)

    # --- at the end ---------------------------------------------------------------

    def final(self, value):
        """A result value with staged paths replaced by the final ones."""
        return self.renamed.get(value, value) if isinstance(value, str) else value

    def commit(self):
        """Close every sink and move every staged file onto its final name, or none."""
        self._close_sinks()
        if self.files is not None:
            self.files.finish()
            self.files = None

    def discard(self):
        """Close every sink and delete whatever was staged: the destinations stay as they were."""
        self._close_sinks()
        if self.files is not None:
            self.files.discard()
            self.files = None

    def _close_sinks(self):
        for sink in self.sinks:
            sink.close()
        self.sinks = []


class StagedSink:
    """A feature sink the run can close before its file moves or is deleted.

    QGIS's writer flushes and closes the file when its wrapper is freed; a
    traceback may still hold references to this object, not to the wrapper.
    """

    def __init__(self, sink):
        self._sink = sink

    def __getattr__(self, name):         # addFeatures, lastError, flushBuffer …
        return getattr(self._sink, name)

    def close(self):
        self._sink = None


def _check_writable(name, path):
    folder = os.path.dirname(path)
    if not os.path.isdir(folder):
        problem = "is not a folder" if os.path.exists(folder) else "does not exist"
        raise QgsProcessingException(f"{name}: the folder {folder} {problem}")
    if os.path.isdir(path):
        raise QgsProcessingException(f"{name}: {path} is a folder, not a file")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise QgsProcessingException(f"{name}: cannot write to the folder {folder}")


def _check_extension(definition, name, path):
    extension = os.path.splitext(path)[1][1:].lower()
    if isinstance(definition, QgsProcessingParameterRasterDestination):
        allowed = tuple(bridge.RASTER_FORMATS)       # what bridge.write_geotiff writes
    elif isinstance(definition, QgsProcessingParameterFileDestination):
        allowed = tuple(e.lower() for e in re.findall(r"\*\.(\w+)", definition.fileFilter()))
    elif isinstance(definition, QgsProcessingParameterFeatureSink):
        allowed = tuple(definition.supportedOutputVectorLayerExtensions())
    else:
        return
    if allowed and extension not in allowed:
        raise QgsProcessingException(
            f"{name}: cannot write a .{extension} file; use "
            + ", ".join(f".{e}" for e in allowed))
