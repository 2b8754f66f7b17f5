"""A tiny scene for the command-line tests, and a runner for ``python -m addon``.

The scene (96x54, Cycles CPU, 2 samples, no denoising, float EXR output): a small,
very bright emissive sphere ("lamp") that moves right over frames 1-3, in front of a
dim wall, and a green sphere 4 m nearer, right of centre (out of focus for DOF).
Every surface only emits, so even 2 samples give a nearly noise-free image.
"""

import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SIZE = (96, 54)

SCRIPT = r"""
import bpy, sys
bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
sc = bpy.context.scene
sc.render.engine = 'CYCLES'
sc.cycles.samples = int(sys.argv[-2])
sc.cycles.device = 'CPU'
sc.cycles.use_denoising = False
sc.render.resolution_x, sc.render.resolution_y = %(w)d, %(h)d
sc.render.resolution_percentage = 100
sc.frame_start, sc.frame_end = 1, 3
sc.render.image_settings.file_format = 'OPEN_EXR'
sc.render.image_settings.color_depth = '32'
sc.render.filepath = '//frames/plain_'
cam = bpy.data.objects.new('Cam', bpy.data.cameras.new('Cam'))
sc.collection.objects.link(cam)
sc.camera = cam
cam.location = (0, -6, 0)
cam.rotation_euler = (1.5708, 0, 0)
def material(name, color, strength):
    m = bpy.data.materials.new(name)
    if hasattr(m, 'use_nodes') and not m.node_tree:
        m.use_nodes = True
    b = m.node_tree.nodes['Principled BSDF']
    b.inputs['Base Color'].default_value = (0, 0, 0, 1)  # emission only: no sampling noise
    b.inputs['Emission Color'].default_value = (*color, 1)
    b.inputs['Emission Strength'].default_value = strength
    return m
bpy.ops.mesh.primitive_plane_add(size=30, location=(0, 6, 0), rotation=(1.5708, 0, 0))
bpy.context.object.data.materials.append(material('wall', (0.3, 0.3, 0.3), 0.2))
bpy.ops.mesh.primitive_uv_sphere_add(radius=0.25, location=(-1.0, 0, 0))
lamp = bpy.context.object
lamp.name = 'Lamp'
lamp.data.materials.append(material('lamp', (1.0, 0.8, 0.5), 200.0))
lamp.keyframe_insert('location', frame=1)
lamp.location.x = 1.0
lamp.keyframe_insert('location', frame=3)
for fc in lamp.animation_data.action.fcurves if hasattr(lamp.animation_data.action, 'fcurves') else []:
    for k in fc.keyframe_points:
        k.interpolation = 'LINEAR'
bpy.ops.mesh.primitive_uv_sphere_add(radius=0.3, location=(0.55, -4.0, -0.15))
bpy.context.object.data.materials.append(material('near', (0.2, 0.6, 0.2), 4.0))
sc.world = bpy.data.worlds.new('dark')
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[-1])
"""


def make_scene(path, *, samples=2):
    """Write the tiny scene to ``path`` (a subprocess, so the test process's bpy
    state is untouched)."""
    script = SCRIPT % {"w": SIZE[0], "h": SIZE[1]}
    proc = subprocess.run(
        [sys.executable, "-c", script, "--", str(samples), str(path)],
        capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0 and os.path.isfile(path), proc.stderr[-2000:]
    return str(path)


def rtfx(*args, timeout=300):
    """Run ``python -m addon ARGS`` from the checkout; returns the CompletedProcess."""
    return subprocess.run(
        [sys.executable, "-m", "addon", *map(str, args)],
        capture_output=True, text=True, timeout=timeout, cwd=ROOT,
    )


def frame_lines(stdout):
    return [line for line in stdout.splitlines() if line.startswith("frame ")]
