"""Atomic file writes: write to a temporary name in the target's folder, then
rename over the target, so an interrupted or failed write never leaves a partial
file under the final name.

Temporary files and folders carry their owner in the name
(``.rtfx-tmp-<pid>-<host>-...``, ``rtfx-frame-<pid>-<host>-...``): a killed run
cannot remove its own, and :func:`remove_stale` lets the next run remove them
without touching those of a run still going: a leftover is stale when its process
on this machine is gone, or, when it comes from another machine (a shared output
folder), when it has not changed for :data:`STALE_AGE` seconds.
"""

import contextlib
import os
import re
import shutil
import socket
import sys
import tempfile
import time
import zlib

TMP_PREFIX = ".rtfx-tmp-"
#: Leftovers from another machine older than this (s) are taken to be stale: a
#: temporary output lives as long as one file write.
STALE_AGE = 3600.0
_HOST = f"{zlib.crc32(socket.gethostname().encode()) & 0xFFFFFFFF:08x}"
_OWNED = re.compile(r"(\d+)-([0-9a-f]{8})-")


def owned_prefix(kind):
    """A temporary name prefix for ``kind`` (``.rtfx-tmp-``, ``rtfx-frame-``) that
    names this process and machine."""
    return f"{kind}{os.getpid()}-{_HOST}-"


def _alive(pid):
    if pid == os.getpid():
        return True
    if sys.platform == "win32":  # os.kill would end the process there
        import ctypes

        handle = ctypes.windll.kernel32.OpenProcess(0x1000, False, pid)
        if not handle:
            return False
        code = ctypes.c_ulong()
        ctypes.windll.kernel32.GetExitCodeProcess(handle, ctypes.byref(code))
        ctypes.windll.kernel32.CloseHandle(handle)
        return code.value == 259  # STILL_ACTIVE
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def is_stale(path, kind, *, now=None):
    """True when ``path`` (named with :func:`owned_prefix` of ``kind``) was left by
    a run that has ended (see the module's notes)."""
    name = os.path.basename(path)
    if not name.startswith(kind):
        return False
    match = _OWNED.match(name, len(kind))
    if match and match.group(2) == _HOST:
        return not _alive(int(match.group(1)))
    try:
        age = (time.time() if now is None else now) - os.lstat(path).st_mtime
    except OSError:
        return False
    return age > STALE_AGE


def remove_stale(folder, kind):
    """Remove the stale leftovers of ``kind`` in ``folder``; returns their paths."""
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    removed = []
    for name in names:
        path = os.path.join(folder, name)
        if not is_stale(path, kind):
            continue
        try:
            if os.path.isdir(path) and not os.path.islink(path):
                shutil.rmtree(path)
            else:
                os.remove(path)
        except OSError:
            continue
        removed.append(path)
    return removed


def temp_folder(kind):
    """A temporary folder named for this process (``kind`` e.g. ``rtfx-frame-``),
    removed when the block ends."""
    return tempfile.TemporaryDirectory(prefix=owned_prefix(kind))


@contextlib.contextmanager
def atomic_path(path, *, suffix=None):
    """Yield a temporary path beside ``path``; on success it is renamed to ``path``,
    on any exception it is removed. ``suffix`` defaults to ``path``'s extension, for
    writers that choose a format by extension."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    if suffix is None:
        suffix = os.path.splitext(path)[1]
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=owned_prefix(TMP_PREFIX), suffix=suffix)
    os.close(fd)
    try:
        yield tmp
        # mkstemp makes the file private (0600); give it the permissions any new
        # file gets under the current umask.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def write_text(path, text):
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
