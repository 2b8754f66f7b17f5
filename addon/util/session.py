"""RTFX registered for the length of a batch job.

A batch session (``python -m addon`` with the pip bpy module, or a Blender whose
user has not enabled the extension) has not registered RTFX, yet a scene keeps its
effect chain and water settings in RTFX properties, and the water simulation runs
from RTFX frame handlers. Jobs that read scenes run inside :func:`registered`.
"""

import contextlib


def is_registered():
    """True when RTFX's scene properties exist in this Blender."""
    import bpy

    from ..scene.chain import CHAIN

    return hasattr(bpy.types.Scene, CHAIN)


@contextlib.contextmanager
def registered():
    """Register RTFX for the ``with`` block unless it is registered already (the
    enabled extension inside Blender); unregister afterwards only what was
    registered here."""
    from .. import register, unregister

    if is_registered():
        yield
        return
    register()
    try:
        yield
    finally:
        unregister()
