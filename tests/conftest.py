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
REPO = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))


def _ours(obj):
    """Defined in this checkout or in an extension installed into the test user folder
    (not in Blender's own scripts, which live in the environment's site-packages)."""
    module = sys.modules.get(getattr(obj, "__module__", None) or "")
    path = os.path.realpath(getattr(module, "__file__", None) or "/")
    if path.startswith(os.path.realpath(sys.prefix) + os.sep) or "site-packages" in path:
        return False
    return path.startswith((REPO + os.sep, os.path.realpath(USER_RESOURCES) + os.sep))


def leftover_registrations(bpy):
    """Names of the classes and handlers from this checkout that are still registered."""
    found = []
    for name in dir(bpy.app.handlers):
        handlers = getattr(bpy.app.handlers, name)
        if isinstance(handlers, list):
            found += [f"handler {name}: {getattr(f, '__qualname__', f)}" for f in handlers if _ours(f)]
    stack = [bpy.types.bpy_struct]
    while stack:
        for sub in stack.pop().__subclasses__():
            stack.append(sub)
            if _ours(sub) and getattr(sub, "is_registered", False):
                found.append(f"class {sub.__module__}.{sub.__qualname__}")
    return found


_EXIT_STATUS = []


def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS.append(int(exitstatus))
    bpy = sys.modules.get("bpy")
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if bpy is not None and reporter is not None:
        leftovers = leftover_registrations(bpy)
        if leftovers:
            reporter.write_line("warning: tests left registered: " + "; ".join(leftovers),
                                yellow=True)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    # bpy 4.5 hangs at interpreter exit while Blender holds any Python callable (a class,
    # handler, menu draw function, property update callback or timer). Once pytest has
    # reported everything, leave without Blender's teardown so a forgotten unregister
    # cannot stall the run.
    if "bpy" in sys.modules and _EXIT_STATUS:
        sys.stdout.flush()
        sys.stderr.flush()
        shutil.rmtree(USER_RESOURCES, ignore_errors=True)
        os._exit(_EXIT_STATUS[-1])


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
