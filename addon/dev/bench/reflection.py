"""Water offset reflection (EMBM) against Cycles' ray-traced reflection of the same
water frame.

The smoke yard without its smoke, its ground replaced by water: a Principled
surface (IOR 1.33, roughness 0) on a finely divided square whose heights are two
crossing swells of 3 cm and about 1 m wavelength (geometry, so the normals are the
same in the Normal pass and in Cycles' own reflection). The exact
reference is Cycles rendering that water's reflection. The fast path renders the
frame with the water's specular layer off (its Normal pass carries the ripples),
and the reflection either from the mirror camera (the camera reflected in the
water plane, the water hidden: a second render) or the same frame flipped at the
horizon row (no second render), then offsets and Fresnel-mixes it in numpy
(:func:`addon.core.reflection.offset_reflection`). Rows: the Cycles reference
render; each fast path at the strength that scores best and at the default, with
the talk's Fresnel form and, to tell the lookup's error from the form's, with the
exact dielectric Fresnel; the frame without any reflection for scale; and flat
water, where the mirror-camera path differs from Cycles only by the Fresnel form
and the noise. PSNR over the
water pixels only. Time: the renders each path needs, and the numpy step.

Full run: 480x270, 16 samples, render times the median of 3 (flat water: one).
Quick: 160x90, 4 samples.
"""

import os
import tempfile

import numpy as np

from .. import REPO as ROOT
from .measure import psnr, timed

SCENE = os.path.join(ROOT, "example_blends", "smoke_yard.blend")
STRENGTHS = (0.0, 0.01, 0.03, 0.06, 0.12)  # 0.03: the default
RIPPLE = 0.03  # metres: amplitude of the swells


def _water_material():
    import bpy

    mat = bpy.data.materials.new("BenchWater")
    if mat.node_tree is None:
        mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.02, 0.05, 0.06, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.0
    bsdf.inputs["IOR"].default_value = 1.33
    return mat, bsdf


def _water_surface(material, amplitude):
    """A 30 m square of water at z = 0 made of 200 x 200 smooth-shaded quads whose
    heights are two crossing swells of ``amplitude`` metres and about 1 m wavelength
    (real geometry: its normals reach the Normal pass and Cycles' reflection alike)."""
    import bpy

    n, size = 200, 30.0
    xs = np.linspace(-size / 2, size / 2, n + 1)
    x, y = np.meshgrid(xs, xs + 2.0)
    z = amplitude * (np.sin(6.0 * x + 1.3 * y) + np.sin(4.1 * y - 2.2 * x + 0.7)) / 2
    verts = np.stack([x, y, z], -1).reshape(-1, 3)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    quads = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], -1).reshape(-1, 4)
    mesh = bpy.data.meshes.new("BenchWater")
    mesh.from_pydata(verts.tolist(), [], quads.tolist())
    mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
    mesh.materials.append(material)
    obj = bpy.data.objects.new("BenchWater", mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _specular(bsdf, on):
    name = "Specular IOR Level" if "Specular IOR Level" in bsdf.inputs else "Specular"
    bsdf.inputs[name].default_value = 0.5 if on else 0.0


def _water_mask(depth, view, camera_location, height=0.0, tolerance=0.02):
    """Pixels whose surface lies on the water plane, from the Z pass (distance along
    the view axis) and the camera."""
    from ...core.reflection import pixel_uv

    h, w = depth.shape
    u, v = pixel_uv(h, w)
    right, up, back = (np.asarray(view[k]) for k in ("right", "up", "back"))
    ray = ((2 * u - 1) * view["tan_x"])[..., None] * right \
        + ((2 * v - 1) * view["tan_y"])[..., None] * up - back
    z = camera_location[2] + ray[..., 2] * np.where(np.isfinite(depth), depth, 1e10)
    return (np.abs(z - height) < tolerance).astype(np.float32)


def run(quick=False, *, pictures=None, repeats=None):
    """The rows; ``pictures`` (a dict), when given, receives the rippled water's
    frames: the Cycles reference and both fast paths at the default strength;
    ``repeats`` overrides the number of timed runs."""
    import bpy

    from ...core import reflection
    from ...passes.render import render_frame
    from ...scene.camera import view_settings

    if not os.path.isfile(SCENE):
        raise FileNotFoundError(f"{SCENE}: run example_blends/make_smoke_yard.py first")
    width, height, samples, runs = (160, 90, 4, 1) if quick else (480, 270, 16, 3)
    repeats = repeats or runs
    size = f"{width}x{height}"
    bpy.ops.wm.open_mainfile(filepath=SCENE, load_ui=False)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    for o in list(bpy.data.collections["Smoke"].all_objects):
        o.hide_render = True
    bpy.data.objects["Ground"].hide_render = True
    camera = scene.camera
    view = view_settings(scene)
    look = {k: view[k] for k in ("right", "up", "back", "tan_x", "tan_y")}
    mirror = bpy.data.objects.new("MirrorCamera", camera.data)
    scene.collection.objects.link(mirror)
    from mathutils import Matrix

    mirror.matrix_world = Matrix(reflection.mirror_camera(
        [list(r) for r in camera.matrix_world], 0.0).tolist())
    rows = []
    with tempfile.TemporaryDirectory(prefix="rtfx-bench-water-") as folder:

        def render(names, sub):
            path = os.path.join(folder, sub)
            os.makedirs(path, exist_ok=True)
            return render_frame(scene, 1, names, path)

        mat, bsdf = _water_material()
        for ripple, label in ((RIPPLE, "ripples"), (0.0, "flat water")):
            for old in [o for o in scene.objects if o.name.startswith("BenchWater")]:
                old.hide_render = True
            water = _water_surface(mat, ripple)
            _specular(bsdf, True)
            n = repeats if label == "ripples" else 1
            truth_s, (truth, _, _) = timed(lambda: render(["image"], "truth"), n)
            _specular(bsdf, False)
            base_s, (base, _, _) = timed(lambda: render(["image", "normal", "depth"], "base"), n)
            mask = _water_mask(base["depth"], view, tuple(camera.matrix_world.translation),
                               tolerance=ripple + 0.02)
            scene.camera = mirror
            water.hide_render = True
            mirror_s, (mirrored, _, _) = timed(lambda: render(["image"], "mirror"), n)
            water.hide_render = False
            scene.camera = camera
            on = mask > 0.5
            want = truth["image"][on]
            if label == "ripples":
                rows.append(dict(effect="water reflection", path="reference", size=size,
                                 seconds=truth_s, error={},
                                 note=f"Cycles {samples} samples, ray-traced reflection"))
                rows.append(dict(effect="water reflection", path="no reflection", size=size,
                                 seconds=base_s,
                                 error={"psnr_db": psnr(base["image"][on], want)},
                                 note="the water's specular layer off"))
            sources = [("mirror camera", mirrored["image"], 0.5, base_s + mirror_s,
                        "two renders", None),
                       ("mirror camera, exact Fresnel", mirrored["image"], 0.5, base_s + mirror_s,
                        "two renders, the dielectric Fresnel of IOR 1.33", 1.33)]
            if label == "ripples":
                row = reflection.horizon_row(up=look["up"], back=look["back"],
                                             tan_y=look["tan_y"])
                sources.append(("flipped frame", base["image"], row, base_s,
                                f"one render, horizon row {row:.3f}", None))
            default = reflection.SETTINGS.defaults()
            for name, source, horizon, render_s, note, ior in sources:
                scores = {}
                for k in STRENGTHS if label == "ripples" else (0.0,):
                    kw = {**default, "strength": k, "horizon": horizon}

                    def fast(kw=kw, source=source, base=base, mask=mask, ior=ior):
                        return reflection.offset_reflection(base["image"], source, base["normal"],
                                                            mask, **kw, **look, ior=ior)

                    post_s, out = timed(fast, repeats)
                    scores[k] = (psnr(out[on], want), post_s)
                    if pictures is not None and label == "ripples" and k == default["strength"]:
                        pictures["reference"] = truth["image"]
                        pictures[name] = out
                best = max(scores, key=lambda k: scores[k][0])
                picks = {best, default["strength"]} if label == "ripples" else {best}
                for k in sorted(picks):
                    db, post_s = scores[k]
                    rows.append(dict(
                        effect="water reflection",
                        path=f"{name}, {label}" + (f", strength {k}" if label == "ripples" else ""),
                        size=size, seconds=render_s + post_s, error={"psnr_db": db},
                        note=f"{note} + numpy {post_s:.3f} s" + (", best" if k == best else "")))
    return rows
