"""Output sets: stage every file of a run in temporaries, commit them together.

Every writer of :mod:`geotri.io` writes into a temporary folder next to its
output and hands the finished file to an *output set*, which moves it into
place.  Alone, a writer's file is its own set: it appears complete or not at
all.  Inside ``with output_set():`` (what the ``geotri`` command does for a
whole run) nothing appears until the block ends; then all files are moved
into place together, and if one of them cannot be, the others are put back
as they were.

Committing a file:

* without ``overwrite`` the final name is claimed with ``os.link``, which
  fails if the name exists: of two runs writing the same new file, exactly
  one succeeds and the other gets an :class:`InputError`.  For a shapefile
  every member of its file set (``.shp``, ``.dbf``, ``.prj``, ``.qix``,
  ...) counts: an unrelated ``out.dbf`` stops ``out.shp`` too.
* with ``overwrite`` the new file replaces the old one with ``os.replace``;
  the old one is kept (hard-linked) in the temporary folder until the whole
  set is committed, so a failure later in the set can put it back.
* an old SQLite journal (``-journal``, ``-wal``, ``-shm``) or GDAL statistics
  file (``.aux.xml``) next to the final name is set aside the same way: it
  belongs to the file being replaced, and SQLite would apply the journal to
  the new one.

Temporary folders are named ``.NAME.geotri-HOST-PID-XXXXXXXX.tmp``.  A
process that is killed cannot remove its own; whenever geotri writes into
a folder, it removes the temporaries there whose process (same host, that
pid) no longer runs.
"""
from __future__ import annotations

import contextlib
import contextvars
import errno
import logging
import os
import re
import shutil
import signal
import socket
import sys
import tempfile
import threading

from geotri.errors import GeotriError, InputError

__all__ = ["output_set", "atomic_path", "check_target", "check_writable_folder",
           "write_failure", "write_errors", "gdal_messages", "shapefile_members", "SHAPEFILE_PARTS"]

# Files that make up one shapefile.  Any of them existing means the output
# exists; stale ones must not survive next to a new .shp (an old .qix index
# would point at wrong records).
SHAPEFILE_PARTS = (".shp", ".shx", ".dbf", ".prj", ".cpg", ".qix", ".sbn",
                   ".sbx", ".qpj", ".shp.xml")

# Files SQLite (a GeoPackage) and GDAL keep next to a dataset, named after it.
# An old one must not outlive the file it belongs to: SQLite would roll a
# hot journal of the old file back into the new one (corrupting it), and GDAL
# would show the old file's statistics.
_SIDECARS = ("-journal", "-wal", "-shm", ".aux.xml")

_HOST = re.sub(r"[^A-Za-z0-9-]", "", socket.gethostname())[:32]
_TEMPORARY = re.compile(r"^\..+\.geotri-(?P<host>[A-Za-z0-9-]*)-(?P<pid>\d+)-[a-z0-9_]+\.tmp$")
_ACTIVE = contextvars.ContextVar("geotri_output_set", default=None)


@contextlib.contextmanager
def output_set():
    """Commit every file the writers write inside the block together, at its end.

    If the block raises, nothing it wrote appears and existing files are
    untouched.  If moving one file into place fails, the files moved before
    it are put back (new ones removed, replaced ones restored) and a
    :class:`GeotriError` names the file that failed.  A Ctrl+C during the
    commit is held back until the set is either complete or undone, and
    then undoes it.  Sets nest: an inner set joins the outer one.

    Yields
    ------
    OutputSet
        Its ``committed`` attribute lists the final paths once the block
        has ended successfully.

    Examples
    --------
    >>> from geotri.tin import build_tin
    >>> from geotri.io import write_2dm, write_tin
    >>> tin = build_tin([[0, 0, 1], [10, 0, 2], [0, 10, 3]])
    >>> with output_set() as outputs:
    ...     _ = write_tin("out/pair.gpkg", tin, "EPSG:32632", overwrite=True)
    ...     _ = write_2dm("out/pair.2dm", tin, overwrite=True)
    >>> [os.path.basename(p) for p in outputs.committed]
    ['pair.gpkg', 'pair.2dm']
    """
    outputs = OutputSet(parent=_ACTIVE.get())
    token = _ACTIVE.set(outputs)
    try:
        yield outputs
    except BaseException:
        _ACTIVE.reset(token)
        outputs.discard()
        raise
    _ACTIVE.reset(token)
    outputs.finish()


class OutputSet:
    """The staged files of one :func:`output_set` block (see there)."""

    def __init__(self, parent=None):
        self.parent = parent
        self.staged = []
        self.committed = []

    def stage(self, path, overwrite=False, parts=(), every_file=False):
        """A temporary path to write `path` to; moved into place at commit.

        `parts`: as for :func:`atomic_path`.  With `every_file`, every file
        the writer leaves in the temporary folder moves (a writer whose
        format's companion files are not known here: QGIS's).
        """
        staged = _Staged(path, None, overwrite, tuple(parts), every_file)
        # Listed first: an interrupt (Ctrl+C) that lands inside mkdtemp, after
        # the folder exists, still has it removed by discard.
        self.staged.append(staged)
        staged.folder = _make_temp_folder(path)
        return os.path.join(staged.folder, os.path.basename(path))

    def discard(self):
        for staged in self.staged:
            folders = [staged.folder] if staged.folder else _own_temp_folders(staged.path)
            for folder in folders:
                shutil.rmtree(folder, ignore_errors=True)
        self.staged = []

    def finish(self):
        if self.parent is not None:
            self.parent.staged.extend(self.staged)
        else:
            _commit(self.staged)
            self.committed = [staged.path for staged in self.staged]
        self.staged = []


class _Staged:
    def __init__(self, path, folder, overwrite, parts, every_file=False):
        self.path, self.folder, self.overwrite, self.parts = path, folder, overwrite, parts
        self.every_file = every_file

    def members(self):
        """Names of the finished files, the main one last (readers look for it)."""
        main = os.path.basename(self.path)
        if self.every_file:
            names = os.listdir(self.folder)
        elif not self.parts:
            return [main]
        else:
            stem = os.path.splitext(main)[0]
            names = [name for name in os.listdir(self.folder)
                     if _part_of(name, stem, self.parts)]
        return sorted(names, key=lambda name: (name == main, name))


@contextlib.contextmanager
def atomic_path(path, overwrite=False, parts=()):
    """Context manager yielding a temporary path to write instead of `path`.

    On a clean exit the temporary file (and, for a multi-file format, its
    siblings with the extensions in `parts`) is committed to `path` (see
    :func:`output_set`: at once, or with the enclosing set); on any error
    everything temporary is removed and `path` is left as it was.

    Parameters
    ----------
    path : str or os.PathLike
    overwrite : bool
        Allow replacing an existing `path`.
    parts : sequence of str
        Extensions of sibling files that belong to `path` (shapefile parts).

    Examples
    --------
    >>> with atomic_path("out/note.txt", overwrite=True) as tmp:
    ...     with open(tmp, "w") as f:
    ...         _ = f.write("done")
    """
    path = os.path.abspath(os.fspath(path))
    check_target(path, overwrite, parts)
    with output_set() as outputs:
        yield outputs.stage(path, overwrite, parts)


def check_target(path, overwrite=False, parts=()):
    """Raise :class:`InputError` unless a file may be written at `path`.

    The folder must exist, `path` must not be a folder, and without
    `overwrite` neither `path` nor (for a shapefile, `parts` given) any
    member of its file set may exist.

    Examples
    --------
    >>> check_target("out/new_mesh.2dm", overwrite=True)
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        problem = "is not a folder" if os.path.exists(folder) else "does not exist"
        raise InputError(f"{path}: folder {folder} {problem}")
    if os.path.isdir(path):
        raise InputError(f"{path} is a directory")
    if overwrite:
        return
    if os.path.lexists(path):
        raise _exists(path)
    for member in shapefile_members(path, parts):
        raise InputError(f"{member} already exists (a part of the shapefile {path}); "
                         "pass overwrite=True (--overwrite) to replace it")


def check_writable_folder(path):
    """Raise :class:`GeotriError` unless files can be created next to `path`.

    Tries it: makes and removes a temporary folder there (on the way it
    removes temporaries of dead geotri processes).

    Examples
    --------
    >>> check_writable_folder("out/anything.gpkg")
    """
    os.rmdir(_make_temp_folder(os.path.abspath(os.fspath(path))))


def shapefile_members(path, parts=SHAPEFILE_PARTS):
    """Existing files of the file set of shapefile `path` (empty `parts`: none).

    Examples
    --------
    >>> shapefile_members("out/nothing_here.shp")
    []
    """
    if not parts:
        return []
    folder, main = os.path.split(os.path.abspath(os.fspath(path)))
    stem = os.path.splitext(main)[0]
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    return sorted(os.path.join(folder, name) for name in names if _part_of(name, stem, parts))


def _part_of(name, stem, parts):
    return name.startswith(stem + ".") and name[len(stem):].lower() in parts


def _exists(path):
    return InputError(f"{path} already exists; pass overwrite=True (--overwrite) to replace it")


# --- errors -------------------------------------------------------------------

def write_errors():
    """Exception classes that mean "the system could not write the file".

    OSError, and the errors of the GDAL bindings that are loaded (a writer
    imports its library before it can fail in it; nothing is imported here).
    """
    names = {"fiona.errors": ("FionaError",), "fiona._err": ("CPLE_BaseError",),
             "pyogrio.errors": ("DataSourceError", "DataLayerError", "FieldError",
                                "GeometryError", "FeatureError", "CRSError"),
             "rasterio.errors": ("RasterioError",), "rasterio._err": ("CPLE_BaseError",)}
    found = [OSError]
    for module_name, classes in names.items():
        module = sys.modules.get(module_name)
        found += [getattr(module, c) for c in classes if hasattr(module, c)]
    return tuple(found)


def write_failure(path, exc, logged=()):
    """A one-line :class:`GeotriError` saying why `path` could not be written.

    Disk full and locked files are named as such: GDAL's exception is often
    about a later, consequential failure, so the messages it logged on the
    way (`logged`, from :func:`gdal_messages`) are searched too.

    Examples
    --------
    >>> str(write_failure("out/x.gpkg", OSError(28, "No space left on device")))
    'cannot write out/x.gpkg: the disk is full (No space left on device)'
    """
    text = str(exc).strip()
    if text.startswith(("b'", 'b"')) and text[-1:] == text[1]:   # GDAL bytes messages
        text = text[2:-1]
    if isinstance(exc, OSError) and exc.strerror:
        text = exc.strerror + (f": {exc.filename}" if exc.filename else "")
    lowered = " ".join([text, *logged]).lower()
    if (isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT)) \
            or "disk is full" in lowered or "no space left" in lowered or _disk_full(path):
        return GeotriError(f"cannot write {path}: the disk is full ({text})")
    if "database is locked" in lowered or "database table is locked" in lowered:
        return GeotriError(f"cannot write {path}: another program holds a lock on it ({text})")
    if isinstance(exc, PermissionError):
        return GeotriError(f"cannot write {path}: permission denied ({text})")
    return GeotriError(f"cannot write {path}: {text or type(exc).__name__}")


# How rasterio and fiona log a GDAL failure they do not raise.
_UNRAISED_FAILURE = "GDAL signalled an error"


@contextlib.contextmanager
def gdal_messages():
    """Collect the errors GDAL logs through fiona and rasterio during the block.

    Yields the list they are appended to (for :func:`write_failure`).  Also
    the failures (``CE_Failure``) that the bindings only log, at INFO, as
    "GDAL signalled an error: ...": those of GDAL's worker threads and of
    the flush when a dataset is closed, which raise nothing.  A writer that
    finds any of those has failed (a tile not written: a full disk).
    """
    messages = []

    class Collect(logging.Handler):
        def emit(self, record):
            message = record.getMessage()
            if record.levelno >= logging.ERROR or message.startswith(_UNRAISED_FAILURE):
                messages.append(message)

    handler = Collect(logging.INFO)
    loggers = [logging.getLogger(name) for name in ("fiona", "rasterio")]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.addHandler(handler)
        if logger.getEffectiveLevel() > logging.INFO:   # else INFO records are dropped
            logger.setLevel(logging.INFO)
    try:
        yield messages
    finally:
        for logger, level in zip(loggers, levels):
            logger.removeHandler(handler)
            logger.setLevel(level)


def _disk_full(path):
    try:
        return shutil.disk_usage(os.path.dirname(os.path.abspath(path))).free < 64 * 1024
    except OSError:
        return False


# --- temporaries --------------------------------------------------------------

def _make_temp_folder(path):
    # Same folder as the output, so moving it into place is a rename on one
    # file system, never a copy.
    folder = os.path.dirname(path)
    remove_dead_temporaries(folder)
    try:
        return tempfile.mkdtemp(prefix=f".{os.path.basename(path)}.geotri-{_HOST}-{os.getpid()}-",
                                suffix=".tmp", dir=folder)
    except OSError as exc:
        raise write_failure(os.fspath(path), exc) from exc


def _own_temp_folders(path):
    """This process's temporary folders for `path` (by their names)."""
    prefix = f".{os.path.basename(path)}.geotri-{_HOST}-{os.getpid()}-"
    folder = os.path.dirname(path)
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    return [os.path.join(folder, n) for n in names if n.startswith(prefix) and n.endswith(".tmp")]


def remove_dead_temporaries(folder):
    """Remove the temporary folders in `folder` left by dead geotri processes.

    Only names of the form ``.NAME.geotri-HOST-PID-XXXXXXXX.tmp`` with this
    host's name and a pid that no longer runs; folders of other hosts (a
    shared network drive) and of live processes are left alone.
    """
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for name in names:
        match = _TEMPORARY.match(name)
        if match and match["host"] == _HOST and not _process_alive(int(match["pid"])):
            shutil.rmtree(os.path.join(folder, name), ignore_errors=True)


def _process_alive(pid):
    if pid == os.getpid():
        return True
    if os.name == "nt":
        return _windows_process_alive(pid)
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:        # EPERM: it runs, as another user
        return True
    return True


def _windows_process_alive(pid):
    # os.kill(pid, 0) would terminate the process on Windows.
    try:
        import ctypes

        kernel32 = ctypes.WinDLL("kernel32", use_last_error=True)
        handle = kernel32.OpenProcess(0x1000, False, pid)   # QUERY_LIMITED_INFORMATION
        if not handle:
            return ctypes.get_last_error() != 87            # INVALID_PARAMETER: no such pid
        try:
            code = ctypes.c_ulong()
            if not kernel32.GetExitCodeProcess(handle, ctypes.byref(code)):
                return True
            return code.value == 259                         # STILL_ACTIVE
        finally:
            kernel32.CloseHandle(handle)
    except Exception:  # when unsure, keep the folder
        return True


# --- commit -------------------------------------------------------------------

def _commit(staged):
    """Move every staged file into place, or none of them."""
    undo = []
    with _interrupts_held() as interrupted:
        try:
            for entry in staged:
                _commit_one(entry, undo)
                if interrupted():
                    raise KeyboardInterrupt
        except BaseException as exc:
            left = _undo(undo)
            if left:
                raise GeotriError(_undo_failed_message(exc, left, staged)) from exc
            for entry in staged:
                shutil.rmtree(entry.folder, ignore_errors=True)
            raise
    for entry in staged:
        shutil.rmtree(entry.folder, ignore_errors=True)


def _commit_one(entry, undo):
    target_folder = os.path.dirname(entry.path)
    names = entry.members()
    try:
        for stale in _stale_sidecars(target_folder, names):
            _set_aside(stale, entry, undo)
        if entry.overwrite:
            for stale in shapefile_members(entry.path, entry.parts):
                if os.path.basename(stale) not in names:
                    _set_aside(stale, entry, undo)
            for name in names:
                _replace(os.path.join(entry.folder, name), os.path.join(target_folder, name),
                         entry, undo)
        else:
            for member in shapefile_members(entry.path, entry.parts):
                raise InputError(f"{member} already exists (a part of the shapefile "
                                 f"{entry.path}); pass overwrite=True (--overwrite) to "
                                 "replace it")
            for name in names:
                _claim(os.path.join(entry.folder, name), os.path.join(target_folder, name),
                       entry.path, undo)
    except OSError as exc:
        raise write_failure(entry.path, exc) from exc


def _stale_sidecars(folder, names):
    """The sidecar files (`_SIDECARS`) in `folder` of the files `names` (that are not new files)."""
    found = []
    for name in names:
        for suffix in _SIDECARS:
            path = os.path.join(folder, name + suffix)
            if name + suffix not in names and os.path.lexists(path):
                found.append(path)
    return found


def _claim(source, target, path, undo):
    """Give `source` the name `target` only if nothing has that name yet."""
    try:
        os.link(source, target)
    except FileExistsError:
        raise _exists(path) from None
    except OSError:        # a file system without hard links: claim, then fill
        try:
            os.close(os.open(target, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            raise _exists(path) from None
        undo.append((target, lambda: os.remove(target)))
        os.replace(source, target)
        return
    undo.append((target, lambda: os.remove(target)))


def _replace(source, target, entry, undo):
    if os.path.isdir(target) and not os.path.islink(target):
        raise GeotriError(f"cannot write {entry.path}: {target} is a directory")
    if os.path.lexists(target):
        backup = _backup_path(entry, target)
        try:
            os.link(target, backup)       # the old file stays visible until replaced
        except OSError:
            os.replace(target, backup)
        undo.append((target, lambda: os.replace(backup, target)))
    else:
        undo.append((target, lambda: os.remove(target)))
    os.replace(source, target)


def _set_aside(stale, entry, undo):
    backup = _backup_path(entry, stale)
    os.replace(stale, backup)
    undo.append((stale, lambda: os.replace(backup, stale)))


def _backup_path(entry, target):
    return os.path.join(entry.folder, "previous." + os.path.basename(target))


def _undo(undo):
    """Run the ``(file, step)`` undo steps, last first; return the files whose step failed."""
    failed = []
    for target, step in reversed(undo):
        try:
            step()
        except OSError:
            failed.append(target)
    return failed


def _undo_failed_message(exc, failed, staged):
    folders = ", ".join(entry.folder for entry in staged)
    return (f"{exc or type(exc).__name__}; these files could not be put back as they were "
            f"and are from this run: {', '.join(failed)} (the previous versions are kept "
            f"in {folders})")


@contextlib.contextmanager
def _interrupts_held():
    """Hold Ctrl+C (and SIGTERM) back during the block; yield ``interrupted()``.

    Only in the main thread, where Python delivers signals.
    """
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    received = []
    held = [s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None)) if s is not None]
    previous = {}
    for number in held:
        try:
            previous[number] = signal.signal(number, lambda n, frame: received.append(n))
        except (ValueError, OSError):
            pass
    try:
        yield lambda: bool(received)
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
        if received and signal.SIGTERM in received and previous.get(signal.SIGTERM) \
                in (signal.SIG_DFL, None):
            os.kill(os.getpid(), signal.SIGTERM)
