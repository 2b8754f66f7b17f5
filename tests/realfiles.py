"""Where the third-party test files are: EXRs and .blend files other tools and people
made (from public repositories: AcademySoftwareFoundation/openexr-images and the
OpenEXR tests, johannesvollmer/exrs, EmilDohne/cryptomatte-api,
KhronosGroup/glTF-Blender-IO, creativefloworg/creativeflow, BlenderProc), each under
its upstream licence and so not kept in this repository. ``RTFX_REALFILES`` names
the folder (``exr/`` and ``blend/`` inside), else ``shared/realfiles`` beside the
checkout. Tests over them skip where the folder is absent, except under CI, where a
missing folder is an error rather than a quiet skip.
"""

import os

_REPO = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))

ROOT = os.environ.get("RTFX_REALFILES") or os.path.join(
    os.path.dirname(_REPO), "shared", "realfiles")
EXR = os.path.join(ROOT, "exr")
BLEND = os.path.join(ROOT, "blend")

if os.environ.get("CI") and not os.path.isdir(ROOT):
    raise RuntimeError(f"third-party test files not found at {ROOT} (set RTFX_REALFILES)")
