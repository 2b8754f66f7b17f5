"""A thread pool for the fast paths' bands of rows.

The fast paths work band by band of rows (so that a band stays in cache), and the
bands of one step write disjoint rows from inputs that no band changes, with the
same sums per pixel whichever band computes them: they can run on several threads
(numpy releases the GIL in its loops) and the result is the same, bit for bit, for
any number of threads.

``RTFX_THREADS`` (environment) sets the number of threads: a whole number >= 1;
unset or empty, every core (``os.cpu_count()``). 1 runs the bands in order on the
calling thread.
"""

import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

ENV = "RTFX_THREADS"

_lock = threading.Lock()
_pool = None
_pool_size = 0


def thread_count():
    """The number of threads :func:`run_bands` uses (from ``RTFX_THREADS``)."""
    text = os.environ.get(ENV, "").strip()
    if not text:
        return max(1, os.cpu_count() or 1)
    try:
        count = int(text)
    except ValueError:
        count = 0
    if count < 1:
        raise ValueError(f"{ENV}: must be a whole number >= 1, got {text!r}")
    return count


def _executor(count):
    global _pool, _pool_size
    with _lock:
        if _pool is None or _pool_size != count:
            if _pool is not None:
                _pool.shutdown(wait=False)
            _pool = ThreadPoolExecutor(max_workers=count, thread_name_prefix="rtfx")
            _pool_size = count
        return _pool


#: Each thread's scratch: thread id -> (views by (name, dtype, shape), buffers by
#: (name, dtype)). Kept here, not in thread-local storage, so that :func:`release`
#: can give back every thread's buffers at once.
_stores = {}

#: Views of a thread's scratch buffers kept for their shapes (beyond this many, dropped).
_VIEWS_KEPT = 256


def _store():
    ident = threading.get_ident()
    store = _stores.get(ident)
    if store is None:
        store = _stores[ident] = ({}, {})
    return store


def release():
    """Give back every thread's scratch buffers (a render job calls it when its last
    frame is done: the buffers are reused from frame to frame, and are not worth
    keeping between jobs). Call it when no bands are running."""
    _stores.clear()


def scratch(name, shape, dtype=np.float32):
    """A temporary array of ``shape`` (a tuple) for a band's work, owned by the
    calling thread and reused by its later calls with the same ``name`` (so it stays in
    that core's cache instead of being allocated and faulted in for every band). Its
    contents are whatever the last use left; it is valid until the thread asks for
    ``name`` again."""
    views, buffers = _store()
    key = (name, dtype, shape)
    view = views.get(key)
    if view is not None:  # the common case, a band of the shape before: no allocation
        return view
    size = math.prod(shape)
    buf = buffers.get((name, dtype))
    if buf is None or buf.size < size:
        buf = buffers[(name, dtype)] = np.empty(size, dtype)
        for old in [k for k in views if k[:2] == (name, dtype)]:
            del views[old]  # views of the buffer given up
    if len(views) >= _VIEWS_KEPT:
        views.clear()
    view = views[key] = buf[:size].reshape(shape)
    return view


#: Largest temporary (bytes) that :func:`temporary` keeps per thread and name.
TEMPORARY_BYTES = 4 * 1024 * 1024


def temporary(name, shape, dtype=np.float32):
    """:func:`scratch` for a temporary of at most :data:`TEMPORARY_BYTES` (a band's:
    numpy's fresh arrays of more than a few hundred KiB come from the system as new
    pages, and faulting them in costs more than the arithmetic done on them), else a
    new array (a whole image's is not kept)."""
    view = _store()[0].get((name, dtype, shape))
    if view is not None:
        return view
    if math.prod(shape) * np.dtype(dtype).itemsize > TEMPORARY_BYTES:
        return np.empty(shape, dtype)
    return scratch(name, shape, dtype)


def run_bands(work, starts):
    """Call ``work(start)`` for every start row in ``starts``, on the pool when there
    are several threads and several bands (a band's exception is raised here).
    ``work`` must write only its own band's rows."""
    starts = list(starts)
    count = thread_count()
    if count == 1 or len(starts) < 2 or threading.current_thread().name.startswith("rtfx"):
        for start in starts:
            work(start)
        return
    for _ in _executor(count).map(work, starts):
        pass


def map_in_order(work, items):
    """``work(item)`` for every item, yielded in the items' order while the pool
    works ahead on the next ones (in order on the calling thread with one thread)."""
    items = list(items)
    count = thread_count()
    if count == 1 or len(items) < 2 or threading.current_thread().name.startswith("rtfx"):
        yield from map(work, items)
        return
    yield from _executor(count).map(work, items)
