"""geotri QGIS plugin: a Processing provider (id ``geotri``).

Works under ``qgis_process`` too, where ``iface`` is None and only
``initProcessing`` is called.
"""


def classFactory(iface):
    from .plugin import GeotriPlugin
    return GeotriPlugin(iface)
