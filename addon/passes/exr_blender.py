"""Read the OpenEXR codecs numpy does not decode (PIZ, B44, B44A, DWAA, DWAB)
through Blender.

bpy hands out no pixels of a multilayer file and drops every channel but RGBA of
a single-layer one, but a compositor Image node exposes each pass of a multilayer
file as an output. So the part to read is copied, chunks untouched, into a
single-part file whose channels are renamed ``rtfx.cNNNN.<component>``: every
channel becomes a one-channel pass Blender exposes by that name, whatever the
original naming (root RGBA, ``depth.Z``, views, parts). The new names sort in
the file's channel order, so the compressed chunks stay valid, and keep each
channel's last component, which DWA's compressor classifies channels by. Each
wanted pass is then composited alone into an uncompressed EXR, read back with
numpy.

Only files that :func:`addon.passes.exr_check.check` passed come here, so
Blender never sees a chunk that lies outside the file. Damaged data inside a
chunk is another matter: Blender's OpenEXR reader logs the error on stderr
(``EXR_ERR_CORRUPT_CHUNK ...``) and hands back an image anyway, partly black.
Its log is the only report there is, so it is captured while the file is read
(:func:`addon.passes.blender_log.decode_errors`): any decode error fails the file.
"""

import os
import struct
import tempfile

import numpy as np

from . import exr_check, exr_read
from .blender_log import decode_errors

LAYER = "rtfx"
_DROP = {"channels", "name", "type", "chunkCount", "view", "multiView", "dataWindow",
         "displayWindow", "version"}


def _attr(name, kind, payload):
    return (name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(payload))
            + payload)


def _groups(exr, part):
    """Socket of each channel: ``{channel: (socket, index in that socket)}``.

    DWA compresses the R, G and B of one layer together (colour space conversion
    over the triple), so a layer's R, G, B stay one pass (Blender then shows a
    colour output) when they are next to each other in the file's channel order;
    every other channel is a pass of its own."""
    names = [c.name for c in part.channels]
    triples = {}
    for i, name in enumerate(names):
        prefix, _, comp = name.rpartition(".")
        if comp.upper() in ("R", "G", "B"):
            triples.setdefault(prefix, {})[comp.upper()] = i
    out = {}
    for prefix, members in triples.items():
        order = sorted(members.values())
        if len(members) == 3 and order[2] - order[0] == 2:
            for comp, i in members.items():
                out[names[i]] = (f"c{order[0]:04d}", "RGB".index(comp))
        elif len(members) == 3 and part.compression_name.startswith("DWA"):
            raise exr_read.ExrDataError(
                f"{exr.path}: the R, G, B of layer {prefix or 'root'!r} are not next to each "
                f"other in its channel list, which this {part.compression_name} file needs "
                "to be read here; write it with ZIP or PIZ compression")
    for i, name in enumerate(names):
        out.setdefault(name, (f"c{i:04d}", 0))
    return out


def single_part_copy(exr, part, path):
    """Write ``part`` of ``exr`` to ``path`` as a single-part file, channels renamed
    (see the module's notes), data and display window at the origin. Returns
    ``{original channel name: (socket name, index in the socket's pixels)}``."""
    names, chlist = _groups(exr, part), b""
    for c in part.channels:
        comp = c.name.rpartition(".")[2] or "V"
        chlist += (f"{LAYER}.{names[c.name][0]}.{comp}".encode() + b"\0"
                   + struct.pack("<iBxxxii", c.pixel_type, 0, c.x_sampling, c.y_sampling))
    box = struct.pack("<4i", 0, 0, part.width - 1, part.height - 1)
    header = _attr("channels", "chlist", chlist + b"\0")
    header += _attr("dataWindow", "box2i", box) + _attr("displayWindow", "box2i", box)
    for name, kind, raw in part.raw:
        if name not in _DROP:
            header += _attr(name, kind, raw)
    flags = 2 | (0x200 if part.tiles else 0) | 0x400
    head = exr_check.MAGIC + struct.pack("<I", flags) + header + b"\0"
    prefix = 4 if exr.multipart else 0
    y0 = part.data_window[1]
    chunks = []
    with open(exr.path, "rb") as f:
        for offset in part.offsets:
            f.seek(offset + prefix)
            if part.tiles:
                chunk_head = f.read(20)
                length = struct.unpack_from("<i", chunk_head, 16)[0]
            else:
                y, length = struct.unpack("<2i", f.read(8))
                chunk_head = struct.pack("<2i", y - y0, length)
            chunks.append(chunk_head + f.read(length))
    pos = len(head) + 8 * len(chunks)
    offsets = []
    for chunk in chunks:
        offsets.append(pos)
        pos += len(chunk)
    with open(path, "wb") as f:
        f.write(head + struct.pack(f"<{len(offsets)}Q", *offsets) + b"".join(chunks))
    return names


def read_channels(exr, part, names):
    """Channels ``names`` of ``part`` as ``{name: (H, W) float32}``, row 0 at the
    top, like :func:`addon.passes.exr_read.read_channels`. ExrDataError when
    Blender cannot decode the data."""
    import bpy

    what = f"{exr.path}: Blender could not decode its {part.compression_name} data"
    with tempfile.TemporaryDirectory(prefix="rtfx-exr-") as folder:
        copy = os.path.join(folder, "part.exr")
        sockets = single_part_copy(exr, part, copy)
        wanted = sorted({sockets[n][0] for n in names})
        with decode_errors() as errors:  # Blender decodes at load and at compositing
            try:
                image = bpy.data.images.load(copy, check_existing=False)
            except RuntimeError as exc:
                raise exr_read.ExrDataError(f"{what} ({exc})") from None
            try:  # a file Blender cannot decode shows no cNNNN outputs
                got = composite_sockets(image, wanted, part.width, part.height, folder,
                                        error=what)
            finally:
                bpy.data.images.remove(image)
    if errors:
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise exr_read.ExrDataError(f"{what}: {errors[0]}{more}")
    return {n: got[sockets[n][0]][..., sockets[n][1]] for n in names}


def composite_sockets(image, sockets, width, height, folder, *, layer="", error=""):
    """Each output ``sockets`` of a compositor Image node showing ``image`` (a
    multilayer EXR), composited alone into an uncompressed float EXR in
    ``folder`` and read back: ``{socket: (H, W, 4) float32}``, row 0 at the top.
    A temporary scene and tree are made and removed."""
    import bpy

    from .. import compat

    scene = bpy.data.scenes.new(".rtfx-split")
    tree = None
    try:
        tree = compat.compositor_tree(scene)
        node = tree.nodes.new("CompositorNodeImage")
        node.image = image
        if layer:
            node.layer = layer
        scene.render.resolution_x, scene.render.resolution_y = width, height
        scene.render.resolution_percentage = 100
        scene.render.use_compositing = True
        scene.render.use_sequencer = False
        compat.set_exr(scene.render.image_settings, multilayer=False, codec="NONE", depth="32")
        target = compat.output_socket(tree)
        out = {}
        for name in sockets:
            socket = compat.find_socket(node.outputs, name) if name in node.outputs else None
            if socket is None:
                raise exr_read.ExrDataError(error or f"no {name!r} output on the Image node")
            for link in list(tree.links):
                tree.links.remove(link)
            tree.links.new(socket, target)
            scene.render.filepath = os.path.join(folder, f"{name}.exr")
            bpy.ops.render.render(write_still=True, scene=scene.name)
            result = exr_check.check(scene.render.filepath)
            rgba = exr_read.read_channels(result, result.parts[0], ["R", "G", "B", "A"])
            out[name] = np.stack([rgba[c] for c in "RGBA"], axis=-1)
        return out
    finally:
        is_group = tree is not None and compat.IS_5X
        bpy.data.scenes.remove(scene)
        if is_group and tree.users == 0:
            bpy.data.node_groups.remove(tree)
