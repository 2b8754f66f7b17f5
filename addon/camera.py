"""The scene camera as depth-of-field settings: the one place that reads focal
length, sensor, f-stop and focus distance (or focus object) off a Blender camera, for
the render-pass path and for filling the inputs of the ``RTFX Z Defocus`` group."""


def focus_distance(camera_object):
    """Distance in metres from the camera to its plane of focus: the focus object's
    depth along the view axis when one is set (as Blender's renderers measure it),
    otherwise the camera's Focus Distance."""
    dof = camera_object.data.dof
    target = dof.focus_object
    if target is None:
        return float(dof.focus_distance)
    local = camera_object.matrix_world.inverted() @ target.matrix_world.translation
    return max(0.0, float(-local.z))


def lens_settings(scene, camera_object=None):
    """The ``dof`` effect's lens settings from ``camera_object`` (default: the scene
    camera), or {} when there is no camera. Keys: focal_length (mm), sensor_width
    (mm, along the fitted axis), f_stop, focus_distance (m)."""
    camera_object = camera_object or scene.camera
    if camera_object is None or camera_object.type != "CAMERA":
        return {}
    cam = camera_object.data
    sensor = cam.sensor_height if cam.sensor_fit == "VERTICAL" else cam.sensor_width
    return {
        "focal_length": float(cam.lens),
        "sensor_width": float(sensor),
        "f_stop": float(cam.dof.aperture_fstop),
        "focus_distance": focus_distance(camera_object),
    }


def _clamped(name, value):
    from .core.dof import EFFECT

    p = EFFECT.param(name)
    return min(max(value, p.min), p.max)


def chain_with_camera(chain, scene):
    """``chain`` with each DOF item whose Use Scene Camera is on given the scene
    camera's lens (clamped to the settings' ranges: Blender allows f-stops and
    sensors the thin-lens model does not). Read it at the frame being rendered:
    focal length and focus may be animated. Items come back as
    ``(name, settings, enabled)``."""
    from .core import pipeline
    from .core.dof import EFFECT

    lens = {k: _clamped(k, v) for k, v in lens_settings(scene).items()}
    out = []
    for _, name, settings, enabled in pipeline.chain_items(chain):
        use = settings.get("use_camera", EFFECT.param("use_camera").default)
        if name == "dof" and use and lens:
            settings = {**settings, **lens}
        out.append((name, settings, enabled))
    return out


def lens_extra(scene, camera_object=None):
    """Camera facts the ``dof`` effect takes besides its settings: the sensor fit and
    whether the camera is orthographic (no depth blur). {} without a camera."""
    camera_object = camera_object or scene.camera
    if camera_object is None or camera_object.type != "CAMERA":
        return {}
    cam = camera_object.data
    return {"sensor_fit": cam.sensor_fit, "ortho": cam.type == "ORTHO"}


def view_settings(scene, camera_object=None):
    """The scene camera's view for the water reflection: its world axes ``right``,
    ``up``, ``back`` (local x, y, z; it looks along -back) and ``tan_x``, ``tan_y``,
    the tangents of half its field of view across the frame's width and height
    (sensor fit, lens shift ignored, square pixels). {} without a perspective camera."""
    camera_object = camera_object or scene.camera
    if camera_object is None or camera_object.type != "CAMERA" or camera_object.data.type != "PERSP":
        return {}
    cam = camera_object.data
    r = scene.render
    width, height = r.resolution_x * r.pixel_aspect_x, r.resolution_y * r.pixel_aspect_y
    fit = cam.sensor_fit
    if fit == "AUTO":
        fit = "HORIZONTAL" if width >= height else "VERTICAL"
        sensor = cam.sensor_width
    else:
        sensor = cam.sensor_height if fit == "VERTICAL" else cam.sensor_width
    half = sensor / 2.0 / cam.lens
    tan_x, tan_y = (half, half * height / width) if fit == "HORIZONTAL" else (
        half * width / height, half)
    m = camera_object.matrix_world.to_3x3().normalized()
    return {"right": tuple(m.col[0]), "up": tuple(m.col[1]), "back": tuple(m.col[2]),
            "tan_x": float(tan_x), "tan_y": float(tan_y)}
