"""Shared test set-up.

Blender reads and writes a user configuration (preferences, installed extensions) under
the user's home. Before anything can import bpy, point BLENDER_USER_RESOURCES at a fresh
temporary folder so that the tests never read or change a real configuration, and remove
it when the run ends.
"""

import atexit
import os
import shutil
import sys
import tempfile

import pytest

USER_RESOURCES = tempfile.mkdtemp(prefix="rtfx-blender-user-")
os.environ["BLENDER_USER_RESOURCES"] = USER_RESOURCES
atexit.register(shutil.rmtree, USER_RESOURCES, ignore_errors=True)


@pytest.fixture(scope="session")
def bpy():
    """The bpy module; skips the test with the reason when it cannot be imported."""
    try:
        import bpy as module
    except ImportError as exc:
        pytest.skip(f"the bpy module is not importable ({exc}); use a .venv/blender-* python")
    return module


@pytest.fixture
def empty_scene(bpy):
    """A fresh empty file (factory start-up, no objects); returns its scene.

    ``read_homefile`` keeps the preferences (and so the enabled add-ons), unlike
    ``read_factory_settings``, which would also disable add-ons other tests enabled.
    """
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    return bpy.context.scene


@pytest.fixture(scope="session")
def user_resources():
    """The isolated Blender user folder of this test run."""
    return USER_RESOURCES


# Types whose RNA properties an add-on typically extends (PointerProperty and friends).
EXTENDED_TYPES = (
    "Scene", "Object", "Material", "World", "Camera", "Light", "Image", "NodeTree",
    "ViewLayer", "WindowManager",
)


@pytest.fixture(scope="session")
def blender_state(bpy):
    """A function returning what an add-on can leave behind: handlers, registered types,
    RNA properties on the usual ID types, add-on key map items and add-on preferences.
    Compare two snapshots with ``==``."""

    def snapshot():
        handlers = {
            name: list(getattr(bpy.app.handlers, name))
            for name in dir(bpy.app.handlers)
            if isinstance(getattr(bpy.app.handlers, name), list)
        }
        keyconfig = bpy.context.window_manager.keyconfigs.addon
        return {
            "handlers": handlers,
            "types": frozenset(dir(bpy.types)),
            "properties": {
                name: frozenset(getattr(bpy.types, name).bl_rna.properties.keys())
                for name in EXTENDED_TYPES
            },
            "keymap_items": (
                sum(len(km.keymap_items) for km in keyconfig.keymaps) if keyconfig else 0
            ),
            "addon_preferences": frozenset(bpy.context.preferences.addons.keys()),
        }

    return snapshot


@pytest.fixture(scope="session")
def package_classes(bpy):
    """A function returning the Blender classes defined in a package's loaded modules."""

    def classes(package):
        found = set()
        for name, module in list(sys.modules.items()):
            if module is None or not (name == package or name.startswith(package + ".")):
                continue
            for value in vars(module).values():
                if (
                    isinstance(value, type)
                    and issubclass(value, bpy.types.bpy_struct)
                    and value.__module__ == name
                ):
                    found.add(value)
        return found

    return classes
