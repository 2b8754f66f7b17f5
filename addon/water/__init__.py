"""Water heightfield on Blender planes (the talk's water surface, "水面の表現";
``docs/effects/water.md``).

A plane gets simulation settings, float images of height and normals rewritten on
every frame change, and a material using the ``RTFX Water`` shader group. Each
submodule registers its own classes; this package registers them in order.
"""

import importlib

_PARTS = ("props", "sim", "ops", "panel")


def _parts():
    return [importlib.import_module(f"{__package__}.{name}") for name in _PARTS]


def register():
    for part in _parts():
        part.register()


def unregister():
    for part in reversed(_parts()):
        part.unregister()
