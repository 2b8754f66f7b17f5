"""register()/unregister() of the package itself (from the checkout): a clean round trip,
and a failure part-way leaves nothing registered."""

import pytest

pytestmark = [pytest.mark.blender, pytest.mark.compat]


class _Failing:
    """A stand-in submodule whose register or unregister raises."""

    def __init__(self, fail_on):
        self.fail_on = fail_on
        self.calls = []

    def register(self):
        self.calls.append("register")
        if self.fail_on == "register":
            raise RuntimeError("register failed on purpose")

    def unregister(self):
        self.calls.append("unregister")
        if self.fail_on == "unregister":
            raise RuntimeError("unregister failed on purpose")


@pytest.fixture
def package(bpy):
    import addon

    return addon


def _registered(classes):
    return sorted(c.__name__ for c in classes if c.is_registered)


def test_round_trip_leaves_nothing(package, blender_state, package_classes):
    baseline = blender_state()
    from addon import preferences

    package.register()
    try:
        classes = package_classes("addon")
        assert classes and len(_registered(classes)) == len(classes)
        # The preferences list the registered panels and where they are.
        locations = preferences.panel_locations()
        assert locations and all(label and where for label, where in locations)
    finally:
        package.unregister()
    assert not _registered(classes)
    assert preferences.panel_locations() == []
    assert blender_state() == baseline


def test_failed_register_rolls_back(package, blender_state, package_classes, monkeypatch):
    baseline = blender_state()
    real = package._modules()
    failing = _Failing("register")
    monkeypatch.setattr(package, "_modules", lambda: [*real, failing])
    with pytest.raises(RuntimeError, match="on purpose"):
        package.register()
    assert failing.calls == ["register"]  # a module that failed is not asked to unregister
    assert not _registered(package_classes("addon"))
    assert blender_state() == baseline


def test_failed_unregister_still_unregisters_the_rest(package, blender_state, package_classes,
                                                      monkeypatch):
    baseline = blender_state()
    real = package._modules()
    failing = _Failing("unregister")
    middle = len(real) // 2
    monkeypatch.setattr(package, "_modules", lambda: [*real[:middle], failing, *real[middle:]])
    package.register()
    with pytest.raises(RuntimeError, match="on purpose"):
        package.unregister()
    assert failing.calls == ["register", "unregister"]
    assert not _registered(package_classes("addon"))
    assert blender_state() == baseline


def test_empty_scene_fixture_gives_an_empty_file(bpy, empty_scene):
    assert empty_scene == bpy.context.scene
    assert len(bpy.data.objects) == 0 and len(bpy.data.materials) == 0
