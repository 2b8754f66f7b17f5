"""The scene camera as depth-of-field settings: the one place that reads focal
length, sensor, f-stop, focus distance (or focus object) and aperture shape off a
Blender camera, for the render-pass path and for filling the inputs of the ``RTFX Z
Defocus`` group; and the camera record that kept passes carry in their EXR header
(the ``Note`` metadata field, ``rtfx_camera {json}``) for ``apply``."""

import contextlib
import json
import math
import os

from ..core.dof import EFFECT

#: Settings the scene camera gives when Use Scene Camera is on: the rows with a
#: camera field.
LENS_KEYS = tuple(p.name for p in EFFECT.params if p.camera)
#: Prefix of the camera record in an EXR header's Note field.
NOTE_PREFIX = "rtfx_camera "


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
    (mm, along the fitted axis), f_stop, focus_distance (m), aperture_blades,
    aperture_rotation (degrees), aperture_ratio."""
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
        "aperture_blades": int(cam.dof.aperture_blades),
        "aperture_rotation": math.degrees(float(cam.dof.aperture_rotation)),
        "aperture_ratio": float(cam.dof.aperture_ratio),
    }


def _clamped(name, value):
    p = EFFECT.param(name)
    return min(max(value, p.min), p.max)


def chain_with_camera(chain, scene):
    """``chain`` with each DOF item whose Use Scene Camera is on given the scene
    camera's lens (clamped to the settings' ranges: Blender allows f-stops and
    sensors the thin-lens model does not). Read it at the frame being rendered:
    focal length and focus may be animated. Items come back as
    ``(name, settings, enabled)``."""
    return chain_with_lens(chain, lens_settings(scene))


def chain_with_lens(chain, lens):
    """``chain`` with each DOF item whose Use Scene Camera is on given ``lens`` (the
    settings of :func:`lens_settings`, clamped to their ranges). A
    :class:`~addon.core.chain.Chain` gives a new Chain (only the steps the lens
    changes are checked again); plain items give plain ``(name, settings, enabled)``."""
    from ..core import pipeline
    from ..core.chain import Chain

    lens = {k: _clamped(k, v) for k, v in lens.items()}

    def change(name, settings):
        use = settings.get("use_camera", EFFECT.param("use_camera").default)
        return {**settings, **lens} if name == EFFECT.name and use and lens else settings

    if isinstance(chain, Chain):
        return chain.updated(change)
    return [(name, change(name, settings), enabled)
            for _, name, settings, enabled in pipeline.chain_items(chain)]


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


def _camera_steps(chain):
    """``(index, settings)`` of each enabled DOF item whose Use Scene Camera is on."""
    from ..core import pipeline

    for index, name, settings, enabled in pipeline.chain_items(chain):
        if name == EFFECT.name and enabled and settings.get(
                "use_camera", EFFECT.param("use_camera").default):
            yield index, settings


def ignored_lens(chain, lens):
    """What Use Scene Camera replaces: for each DOF item with it on, the lens values
    it holds that are not the defaults and differ from the camera's, as lines of text
    (empty when nothing is ignored or there is no camera)."""
    if not lens:
        return []
    out = []
    for index, settings in _camera_steps(chain):
        lost = [f"{k}={settings[k]:g} (camera {lens[k]:g})" for k in LENS_KEYS
                if k in settings and k in lens and settings[k] != EFFECT.param(k).default
                and abs(settings[k] - _clamped(k, lens[k])) > 1e-6 * max(1.0, abs(lens[k]))]
        if lost:
            out.append(f"dof (effect {index + 1}): Use Scene Camera is on, so the camera's "
                       f"lens replaces {', '.join(lost)}; set dof.use_camera=false to use "
                       "the values given")
    return out


def cameraless_lens(chain):
    """For each DOF item with Use Scene Camera on, when there is no camera to read:
    a line saying that its own lens values are used instead, and which."""
    out = []
    for index, settings in _camera_steps(chain):
        full = EFFECT.settings(settings)
        used = ", ".join(f"{k}={full[k]:g}" for k in LENS_KEYS)
        out.append(f"dof (effect {index + 1}): Use Scene Camera is on but there is no "
                   f"camera to read, so its own lens values are used ({used})")
    return out


def camera_record(scene, camera_object=None):
    """Everything the DOF effect takes from a camera, as one JSON-ready dict: the
    lens settings plus ``sensor_fit`` and ``ortho``; {} without a camera."""
    lens = lens_settings(scene, camera_object)
    if not lens:
        return {}
    return {**lens, **lens_extra(scene, camera_object)}


@contextlib.contextmanager
def stamped_camera(scene):
    """While rendering the passes: the camera record in the EXR header's Note field
    (and no stamp burnt into the passes); the scene's metadata settings are restored
    afterwards."""
    render = scene.render
    keep = (render.use_stamp, render.use_stamp_note, render.stamp_note_text)
    record = camera_record(scene)
    try:
        if record:
            render.use_stamp = False
            render.use_stamp_note = True
            render.stamp_note_text = NOTE_PREFIX + json.dumps(record, sort_keys=True)
        yield
    finally:
        render.use_stamp, render.use_stamp_note, render.stamp_note_text = keep


def record_from_exr(path):
    """The camera record a kept passes EXR carries in its header, or None."""
    from ..passes.exr_check import header_attributes

    try:
        note = header_attributes(path).get("Note")
    except ValueError:
        return None
    if not isinstance(note, str) or not note.startswith(NOTE_PREFIX):
        return None
    return check_record(json.loads(note[len(NOTE_PREFIX):]), f"{path}: camera record")


def check_record(record, where):
    """``record`` validated (numbers in range, a known sensor fit); ValueError naming
    ``where`` and the field otherwise."""
    from ..core.dof import SENSOR_FITS

    if not isinstance(record, dict):
        raise ValueError(f"{where}: expected an object, got {record!r}")
    out = {}
    for key in LENS_KEYS:
        if key in record:
            try:
                out[key] = EFFECT.param(key).check(record[key], effect="dof")
            except ValueError as exc:
                raise ValueError(f"{where}: {exc}") from None
    fit = record.get("sensor_fit", "AUTO")
    if fit not in SENSOR_FITS:
        raise ValueError(f"{where}: sensor_fit must be one of {SENSOR_FITS}, got {fit!r}")
    return {**out, "sensor_fit": fit, "ortho": bool(record.get("ortho", False))}


def record_from_blend(spec):
    """The camera record of ``SCENE.blend[:camera]``: the named camera object, or the
    first scene's camera. ValueError naming what is missing."""
    import bpy

    path, _, name = spec.partition(":") if not os.path.isfile(spec) else (spec, "", "")
    if not os.path.isfile(path):
        raise ValueError(f"--camera-from {spec!r}: no such .blend file {path!r}")
    with bpy.data.libraries.load(path) as (src, dst):
        if name:
            if name not in src.objects:
                raise ValueError(f"--camera-from {spec!r}: no object {name!r} in {path!r}")
            dst.objects = [name]
        else:
            if not src.scenes:
                raise ValueError(f"--camera-from {spec!r}: {path!r} has no scene")
            dst.scenes = src.scenes[:1]
    loaded_scene = dst.scenes[0] if not name else None
    try:
        obj = dst.objects[0] if name else loaded_scene.camera
        if obj is None or obj.type != "CAMERA":
            what = f"object {name!r} is not a camera" if name else "its scene has no camera"
            raise ValueError(f"--camera-from {spec!r}: {what}")
        scene = loaded_scene or bpy.context.scene
        return check_record(camera_record(scene, obj), f"--camera-from {spec!r}")
    finally:
        if loaded_scene is not None:
            bpy.data.scenes.remove(loaded_scene)
        elif dst.objects and dst.objects[0] is not None:
            bpy.data.objects.remove(dst.objects[0])


@contextlib.contextmanager
def own_dof_off(scene, chain):
    """While rendering the passes for a chain that applies RTFX depth of field: the
    camera's own depth of field off (else the frame is blurred twice, by the lens and
    by RTFX); restored afterwards."""
    from ..core import pipeline

    cam = scene.camera
    blur = cam is not None and cam.type == "CAMERA" and cam.data.dof.use_dof and any(
        name == "dof" for name, _ in pipeline.active(chain))
    try:
        if blur:
            cam.data.dof.use_dof = False
        yield
    finally:
        if blur:
            cam.data.dof.use_dof = True
