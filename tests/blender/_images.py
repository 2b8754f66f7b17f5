"""Writing and reading test pictures through Blender's own image IO."""


def write(path, pixels):
    """Save ``pixels`` (``(h, w, 4)``, row 0 at the bottom) to ``path`` in the format its
    extension names; returns the path as a string."""
    from addon.passes.write import output_scene, remove_scene, write_image

    scene = output_scene(str(path))
    try:
        write_image(pixels, str(path), scene)
    finally:
        remove_scene(scene)
    return str(path)


def read(path):
    """The pixels of the picture at ``path`` as Blender loads them."""
    from addon.passes.read import load_pixels

    return load_pixels(str(path))
