"""RTFX: the real-time post effects of Kawase's DOUBLE-S.T.E.A.L talk for Blender.

Registration only: each Blender-facing submodule registers its own classes, in the
order of ``_MODULES``; unregister runs in reverse.
"""

import importlib

# Submodules with register()/unregister(), in registration order.
_MODULES = ("preferences", "chain", "chain_ui", "water")


def _modules():
    return [importlib.import_module(f"{__package__}.{name}") for name in _MODULES]


def register():
    for module in _modules():
        module.register()


def unregister():
    for module in reversed(_modules()):
        module.unregister()
