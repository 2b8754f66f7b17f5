"""Shared test set-up.

Blender reads and writes a user configuration (preferences, installed extensions) under
the user's home. Before anything can import bpy, point BLENDER_USER_RESOURCES at a fresh
temporary folder so that the tests never read or change a real configuration, and remove
it when the run ends.
"""

import atexit
import os
import shutil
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
