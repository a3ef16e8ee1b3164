"""Install the geotri Processing plugin into a QGIS profile, or build its zip.

``python -m geotri.qgis_install`` (or ``geotri qgis-install``) run with the
Python that has geotri installed (a venv made with ``--system-site-packages``
and ``numpy<2``, so QGIS's own GDAL bindings keep working):

1. copies the plugin into ``<profile>/python/plugins/geotri_processing``;
2. writes ``geotri_site.txt`` there: the folders of this Python holding
   geotri, numba and their dependencies, which the plugin puts in front of
   QGIS's ``sys.path`` before importing geotri;
3. enables the plugin in the profile's ``QGIS/QGIS3.ini``;
4. compiles geotri's kernels into the numba cache the plugin uses
   (``<profile>/geotri/numba-cache``, or ``NUMBA_CACHE_DIR`` when set), in a
   new Python process, so that the first algorithm run in QGIS does not
   spend a minute compiling (``--no-compile`` leaves that to the first run).

``--zip PATH`` instead writes a zip for "Plugins > Install from ZIP" (then
geotri must be importable in QGIS some other way, e.g. ``GEOTRI_SITE``).
This module imports nothing from QGIS.
"""
import argparse
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

from .errors import GeotriError

PLUGIN_NAME = "geotri_processing"
_SKIP = ("__pycache__", "geotri_site.txt")


def plugin_source():
    """The plugin's folder: ``processing_provider`` next to the geotri package."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parent / "processing_provider", here / "_qgis_plugin"):
        if (candidate / "metadata.txt").exists():
            return candidate
    raise GeotriError(
        "the QGIS plugin files were not found next to geotri (install geotri from a "
        "source checkout, or use the plugin zip)")


def profile_dir(profile="default", config_path=None):
    """The QGIS 3 profile folder (QGIS_CUSTOM_CONFIG_PATH is honoured, as QGIS does)."""
    base = config_path or os.environ.get("QGIS_CUSTOM_CONFIG_PATH")
    if base:
        return Path(base) / "profiles" / profile
    if sys.platform == "win32":
        root = Path(os.environ["APPDATA"]) / "QGIS" / "QGIS3"
    elif sys.platform == "darwin":
        root = Path.home() / "Library" / "Application Support" / "QGIS" / "QGIS3"
    else:
        root = Path(os.environ.get("XDG_DATA_HOME", Path.home() / ".local" / "share")) \
            / "QGIS" / "QGIS3"
    return root / "profiles" / profile


def site_folders():
    """Folders of this Python that QGIS needs to import geotri and its dependencies."""
    import geotri
    folders = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"],
               str(Path(geotri.__file__).resolve().parent.parent)]
    return list(dict.fromkeys(folders))


def kernel_cache(profile="default", config_path=None):
    """The numba cache of the plugin in this profile (the rule of its bridge.py)."""
    return Path(os.environ.get("NUMBA_CACHE_DIR")
                or profile_dir(profile, config_path) / "geotri" / "numba-cache")


def compile_kernels(cache):
    """Compile every kernel into ``cache``: ``geotri._warmup`` in a new Python.

    A new process, because numba reads ``NUMBA_CACHE_DIR`` once, when it is
    first imported; the geotri it imports is this one (the same files, so
    the plugin finds the cached code under the same source paths).
    """
    import geotri
    root = str(Path(geotri.__file__).resolve().parent.parent)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    paths = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p and p != root]
    env["PYTHONPATH"] = os.pathsep.join([root, *paths])
    done = subprocess.run([sys.executable, "-m", "geotri._warmup"], env=env)
    if done.returncode != 0:
        raise GeotriError(f"compiling the kernels into {cache} failed (exit "
                          f"{done.returncode}); the first run in QGIS will compile them")


def _copy_plugin(target):
    if target.is_symlink() or target.is_file():
        target.unlink()
    elif target.exists():
        shutil.rmtree(target)
    shutil.copytree(plugin_source(), target, ignore=shutil.ignore_patterns(*_SKIP))


def enable_in_ini(ini):
    """Set ``[PythonPlugins] geotri_processing=true``, editing only that line.

    A plain text edit: QGIS3.ini is Qt's INI dialect, which configparser
    would rewrite (case, escapes) and so could damage.
    """
    ini.parent.mkdir(parents=True, exist_ok=True)
    lines = ini.read_text(encoding="utf-8").splitlines() if ini.exists() else []
    entry = f"{PLUGIN_NAME}=true"
    try:
        start = lines.index("[PythonPlugins]")
    except ValueError:
        lines += ["", "[PythonPlugins]", entry]
    else:
        end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("[")),
                   len(lines))
        keep = [ln for ln in lines[start + 1:end] if not ln.startswith(f"{PLUGIN_NAME}=")]
        lines[start + 1:end] = [entry] + keep
    ini.write_text("\n".join(lines) + "\n", encoding="utf-8")


def install(profile="default", config_path=None, sites=None):
    """Install into a profile; returns the plugin folder."""
    import numpy
    if int(numpy.__version__.split(".")[0]) >= 2:
        print(f"warning: this Python has numpy {numpy.__version__}; QGIS 3.22's GDAL "
              "bindings need numpy < 2 (pip install 'numpy<2')", file=sys.stderr)
    prof = profile_dir(profile, config_path)
    target = prof / "python" / "plugins" / PLUGIN_NAME
    target.parent.mkdir(parents=True, exist_ok=True)
    _copy_plugin(target)
    sites = site_folders() if sites is None else sites
    (target / "geotri_site.txt").write_text(
        "# Put in front of sys.path by the plugin before importing geotri\n"
        + "".join(f"{s}\n" for s in sites), encoding="utf-8")
    enable_in_ini(prof / "QGIS" / "QGIS3.ini")
    return target


def build_zip(path):
    """A zip for "Install from ZIP": one top folder, geotri_processing/."""
    src = plugin_source()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for file in sorted(src.rglob("*")):
            rel = file.relative_to(src)
            if file.is_file() and not any(part in _SKIP for part in rel.parts):
                z.write(file, Path(PLUGIN_NAME) / rel)
    return path


def add_arguments(parser):
    parser.add_argument("--profile", default="default", help="QGIS profile name")
    parser.add_argument("--config-path", help="QGIS settings folder (default: "
                        "$QGIS_CUSTOM_CONFIG_PATH, else QGIS's standard one)")
    parser.add_argument("--zip", metavar="PATH", help="write the plugin zip instead")
    parser.add_argument("--no-compile", action="store_true",
                        help="do not compile the kernels into the plugin's cache now "
                             "(the first run in QGIS then takes a minute longer)")


def run(args):
    if args.zip:
        print(build_zip(args.zip))
        return 0
    target = install(args.profile, args.config_path)
    print(f"installed {target} and enabled it", flush=True)
    if not args.no_compile:
        cache = kernel_cache(args.profile, args.config_path)
        print(f"compiling kernels into {cache} (first run only, about a minute)...",
              flush=True)
        compile_kernels(cache)
    print("restart QGIS (Processing Toolbox: geotri)")
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m geotri.qgis_install",
                                     description=__doc__.split("\n")[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
