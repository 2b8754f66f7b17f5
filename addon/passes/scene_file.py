"""Open the .blend a subcommand names, after checking it is one.

``SCENE`` ``-`` means the file already open: inside Blender
(``blender -b shot.blend --python-expr ... -- render -``) that is ``shot.blend``;
with ``python -m addon`` it is Blender's empty start-up file.
"""

import os

# .blend files start with "BLENDER"; compressed ones are gzip (older) or zstd.
_MAGICS = (b"BLENDER", b"\x1f\x8b", b"\x28\xb5\x2f\xfd")


def check_blend(path):
    """Raise ValueError naming ``path`` unless it is an existing .blend file."""
    if path == "-":
        return
    if not os.path.isfile(path):
        raise ValueError(f"SCENE {path!r}: no such file")
    with open(path, "rb") as f:
        head = f.read(8)
    if not any(head.startswith(m) for m in _MAGICS):
        raise ValueError(f"SCENE {path!r}: not a .blend file")


def open_scene(path, name="", *, option="--scene"):
    """Open ``path`` (unless ``-``) and return its scene ``name`` (default its
    active scene); ValueError naming ``option`` and the file's scenes when there is
    no such one."""
    import bpy

    check_blend(path)
    if path != "-":
        try:
            bpy.ops.wm.open_mainfile(filepath=os.path.abspath(path), load_ui=False)
        except RuntimeError as exc:
            raise ValueError(f"SCENE {path!r}: Blender cannot open it ({exc})") from None
    if not name:
        return bpy.context.scene
    scene = bpy.data.scenes.get(name)
    if scene is None:
        known = ", ".join(repr(s.name) for s in bpy.data.scenes)
        raise ValueError(f"{option}: {path!r} has no scene {name!r} (scenes: {known})")
    return scene


def save_copy(path):
    """Save the open file as a copy at ``path``, whole or not at all (temporary name,
    then rename); RuntimeError or OSError when Blender or the disk refuses."""
    import bpy

    from ..util.atomic import atomic_path

    with atomic_path(path) as tmp:
        # Blender keeps a file it saves over as a .blend1 backup: start from none.
        os.remove(tmp)
        bpy.ops.wm.save_as_mainfile(filepath=tmp, copy=True)



def missing_files(limit=5):
    """Lines naming the files the open .blend refers to but that are not there:
    linked libraries and image files (not packed). Blender renders on without them
    (linked data missing, images pink or black), so a render should say so."""
    import bpy

    def absent(path, block):
        full = bpy.path.abspath(path, library=getattr(block, "library", None))
        return bool(path) and not os.path.exists(full)

    lines = []
    libraries = [lib.filepath for lib in bpy.data.libraries if absent(lib.filepath, None)]
    images = [img.filepath for img in bpy.data.images
              if img.source in {"FILE", "SEQUENCE", "MOVIE", "TILED"} and img.packed_file is None
              and absent(img.filepath, img)]
    for what, paths in (("linked library", libraries), ("image file", images)):
        if paths:
            shown = ", ".join(repr(p) for p in paths[:limit])
            more = f" and {len(paths) - limit} more" if len(paths) > limit else ""
            lines.append(f"{len(paths)} {what}{'s' if len(paths) > 1 else ''} missing: "
                         f"{shown}{more}")
    return lines
