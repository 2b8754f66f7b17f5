"""Gloss-filtered environment mip maps in Blender: level files (:mod:`.files`), the
``gloss-mips`` command (:mod:`.cli`) and the Image editor operator (:mod:`.ops`).
The filter itself is :mod:`addon.core.gloss`; the shader group that samples the
levels is :mod:`addon.nodes.specs.gloss`."""


def register():
    from . import ops

    ops.register()


def unregister():
    from . import ops

    ops.unregister()
