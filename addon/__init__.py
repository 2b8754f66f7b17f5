"""RTFX: the real-time post effects of Kawase's DOUBLE-S.T.E.A.L talk for Blender.

Registration only: each Blender-facing submodule registers its own classes, in the
order of ``_MODULES``; unregister runs in reverse. A submodule that fails to register
takes the ones before it down with it, so a failed enable leaves nothing behind.
"""

import contextlib
import importlib

# Submodules with register()/unregister(), in registration order.
_MODULES = ("preferences", "scene.chain", "scene.panel", "passes.reduced_panel", "water",
            "passes.operator", "nodes.assets", "nodes.ops", "nodes.water_ops", "nodes.panel", "gloss")


def _modules():
    return [importlib.import_module(f"{__package__}.{name}") for name in _MODULES]


def register():
    registered = []
    try:
        for module in _modules():
            module.register()
            registered.append(module)
    except Exception:
        # Roll back; the registration error is the one worth reporting.
        with contextlib.suppress(Exception):
            _unregister(registered)
        raise


def unregister():
    _unregister(_modules())


def _unregister(modules):
    # Every module gets its turn even if one before it fails; the first error is raised.
    error = None
    for module in reversed(modules):
        try:
            module.unregister()
        except Exception as exc:
            error = error or exc
    if error is not None:
        raise error
