"""The RTFX node groups as an Asset Browser library.

:func:`export_library` builds every RTFX node group, marks each one as an asset
(description, tags, author, licence) in the catalog "RTFX", writes them to
``rtfx_node_groups.blend`` in a folder and writes (or extends) the folder's catalog
file ``blender_assets.cats.txt`` beside it. Add the folder under Preferences > File
Paths > Asset Libraries and the groups appear in the Asset Browser (and the
compositor's asset shelf in the versions that have one) under the catalog "RTFX".
Blender reads files written by a newer version only partly: write the library
with the oldest Blender that will use it.

The open file is left as it was: groups the export had to build are removed again,
groups that were not assets are unmarked, and existing assets get their metadata
back. Both files are written whole (temporary name, then rename); a catalog file
that cannot be read is refused before anything is written.

Each asset gets a preview of what it does (:mod:`addon.nodes.previews`: the group
applied to a small reference frame, a Cycles swatch for shader groups), stored as
its ID preview, which the library file keeps and the Asset Browser shows.

Works the same on Blender 4.5, 5.0 and 5.3: ``ID.asset_mark``, ``AssetMetaData``
(``description``, ``author``, ``license``, ``catalog_id``, ``tags.new``) and
``bpy.data.libraries.write`` are unchanged between them (``path_remap`` changed from
a bool to an enum in 5.3, so it is left at its default). ``catalog_simple_name``
is read-only from Python; Blender resolves the catalog from ``catalog_id`` and the
catalog file.
"""

import os
import uuid

import bpy
import numpy as np

from .. import api
from ..util.atomic import atomic_path, write_text
from ..util.registration import registrar
from . import builder, previews

LIBRARY_FILE = "rtfx_node_groups.blend"
CATALOG_FILE = "blender_assets.cats.txt"
CATALOG_PATH = "RTFX"
#: Fixed, so that exporting again (or on another machine) lands in the same catalog.
CATALOG_ID = str(uuid.uuid5(uuid.NAMESPACE_DNS, "catalog.rtfx.extension"))
AUTHOR = "RTFX"
LICENSE = "GPL-3.0-or-later"
TAG = "RTFX"
_KIND_TAGS = {"CompositorNodeTree": "Compositor", "ShaderNodeTree": "Shader"}

CATALOG_HEADER = """\
# This is an Asset Catalog Definition file for Blender.
#
# Empty lines and lines starting with `#` will be ignored.
# The first non-ignored line should be the version indicator.
# Other lines are of the format "UUID:catalog/path/for/assets:simple catalog name"

VERSION 1

"""


# --------------------------------------------------------------------------- catalog file


def parse_catalogs(text, *, where=CATALOG_FILE):
    """The catalogs of a catalog definition file: ``[(uuid, path, simple_name)]``.

    Raises ValueError naming ``where`` and the line for a missing or unsupported
    ``VERSION`` line, a malformed entry, a bad UUID or a UUID used twice."""
    catalogs = []
    version = None
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if version is None:
            if line != "VERSION 1":
                raise ValueError(f"{where}: line {number}: expected 'VERSION 1', got {line!r}")
            version = 1
            continue
        parts = line.split(":", 2)
        if len(parts) < 2:
            raise ValueError(f"{where}: line {number}: expected UUID:path:name, got {line!r}")
        ident, path = parts[0].strip(), parts[1].strip().strip("/")
        try:
            ident = str(uuid.UUID(ident))
        except ValueError:
            raise ValueError(f"{where}: line {number}: {parts[0]!r} is not a UUID") from None
        if not path:
            raise ValueError(f"{where}: line {number}: empty catalog path")
        if any(ident == c[0] for c in catalogs):
            raise ValueError(f"{where}: line {number}: UUID {ident} used twice")
        catalogs.append((ident, path, parts[2].strip() if len(parts) > 2 else ""))
    if version is None:
        raise ValueError(f"{where}: no 'VERSION 1' line; not an asset catalog file")
    return catalogs


def catalog_text(existing=None):
    """The catalog file to write and the RTFX catalog's UUID.

    existing: the current file's text (None: there is none). Its lines are kept as
    they are; an existing "RTFX" catalog is reused, otherwise one is appended."""
    if existing is None:
        return CATALOG_HEADER + f"{CATALOG_ID}:{CATALOG_PATH}:{CATALOG_PATH}\n", CATALOG_ID
    catalogs = parse_catalogs(existing)
    for ident, path, _ in catalogs:
        if path == CATALOG_PATH:
            return existing, ident
    if any(ident == CATALOG_ID for ident, _, _ in catalogs):
        raise ValueError(f"{CATALOG_FILE}: the RTFX catalog UUID {CATALOG_ID} names another path")
    text = existing if existing.endswith("\n") or not existing else existing + "\n"
    return text + f"{CATALOG_ID}:{CATALOG_PATH}:{CATALOG_PATH}\n", CATALOG_ID


def _read_catalogs(path):
    if not os.path.exists(path):
        return None
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the catalog file ({exc})") from None


# --------------------------------------------------------------------------- metadata


def describe(group):
    """The asset description of an RTFX group: its own description, else its
    interface and the render passes it reads."""
    if getattr(group, "description", ""):
        return group.description
    from .. import compat

    def names(direction):
        return ", ".join(s.name for s in compat.interface_sockets(group, direction)) or "none"

    kind = _KIND_TAGS.get(group.bl_idname, "node").lower()
    text = (f"{group.name}: RTFX {kind} node group (post effects after Kawase, CEDEC 2002). "
            f"Inputs: {names('INPUT')}. Outputs: {names('OUTPUT')}.")
    passes = builder.meta(group).get("passes") or {}
    if passes:
        wired = "; ".join(f"{name} into {socket}" for name, socket in passes.items())
        text += f" Render passes it reads: {wired}."
    return text


def tags(group):
    """The asset tags of an RTFX group: "RTFX" and its tree kind."""
    return [TAG, _KIND_TAGS.get(group.bl_idname, "Node")]


def _metadata(group):
    """What an existing asset's metadata holds, to put back after the export."""
    data = group.asset_data
    if data is None:
        return None
    return {
        "description": data.description, "author": data.author, "license": data.license,
        "catalog_id": data.catalog_id, "tags": [t.name for t in data.tags],
    }


def _set_metadata(group, values):
    data = group.asset_data
    for key in ("description", "author", "license", "catalog_id"):
        setattr(data, key, values[key])
    for tag in list(data.tags):
        data.tags.remove(tag)
    for name in values["tags"]:
        data.tags.new(name, skip_if_exists=True)


def mark(group, catalog_id):
    """Mark ``group`` as an RTFX asset in the catalog ``catalog_id``."""
    if group.asset_data is None:
        group.asset_mark()
    _set_metadata(group, {
        "description": describe(group), "author": AUTHOR, "license": LICENSE,
        "catalog_id": catalog_id, "tags": tags(group),
    })


# --------------------------------------------------------------------------- export


def _preview_of(group):
    """A group's preview as it is (to put back after the export): None without one."""
    preview = group.preview
    if preview is None or not preview.image_size[0]:
        return None
    w, h = preview.image_size
    pixels = np.empty(w * h * 4, np.float32)
    preview.image_pixels_float.foreach_get(pixels)
    return pixels.reshape(h, w, 4)


def export_library(folder, *, names=None, with_previews=True):
    """Write the RTFX node groups (``names``; default all) as assets into ``folder``,
    each with a rendered preview (``with_previews``).

    Returns ``{"blend": path, "catalogs": path, "groups": [names]}``. Raises
    ValueError for a bad folder, an unreadable catalog file or a group that cannot
    be built; nothing is written then."""
    names = list(api.group_names() if names is None else names)
    if not names:
        raise ValueError("no node groups to export")
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise ValueError(f"{folder!r}: not a folder")
    blend = os.path.join(folder, LIBRARY_FILE)
    cats = os.path.join(folder, CATALOG_FILE)
    text, catalog_id = catalog_text(_read_catalogs(cats))

    saved = {g.name: (g.use_fake_user, _metadata(g)) for g in bpy.data.node_groups}
    own_previews = {g.name: _preview_of(g) for g in bpy.data.node_groups}
    try:
        groups = [api.ensure_node_group(name) for name in names]
        for group in groups:
            mark(group, catalog_id)
            if with_previews:
                previews.store(group, previews.render_preview(group))
        try:
            with atomic_path(blend) as tmp:
                bpy.data.libraries.write(tmp, set(groups), fake_user=True)
            write_text(cats, text)
        except (OSError, RuntimeError) as exc:
            raise ValueError(f"{folder!r}: cannot write the asset library ({exc})") from None
        return {"blend": blend, "catalogs": cats, "groups": [g.name for g in groups]}
    finally:
        _restore(saved)
        for name, pixels in own_previews.items():
            group = bpy.data.node_groups.get(name)
            if group is not None and group.library is None and with_previews:
                if pixels is None:
                    if group.preview is not None:
                        group.preview.image_size = (0, 0)
                else:
                    previews.store(group, pixels)


def _restore(saved):
    """Leave the open file's node groups as they were before the export.

    saved: group name -> (fake user, asset metadata or None) before the export.
    Groups are matched by name, since building may replace a stale group by a new
    one of the same name. New groups are removed once nothing uses them (a nested
    group that a kept group now uses stays). Marking an asset sets its fake user,
    clearing it unsets it: the fake user is put back as it was."""
    for group in bpy.data.node_groups:
        if group.library is not None:  # linked data: never marked here, cannot be edited
            continue
        fake_user, metadata = saved.get(group.name, (False, None))
        if metadata is None and group.asset_data is not None:
            group.asset_clear()
        elif metadata is not None:
            _set_metadata(group, metadata)
        if group.use_fake_user != fake_user:
            group.use_fake_user = fake_user
    removed = True
    while removed:
        removed = False
        for group in list(bpy.data.node_groups):
            if group.name not in saved and group.users == 0:
                bpy.data.node_groups.remove(group)
                removed = True


# --------------------------------------------------------------------------- operator


class RTFX_OT_export_assets(bpy.types.Operator):
    """Write the RTFX node groups as assets in the catalog "RTFX" of an asset library folder"""

    bl_idname = "rtfx.export_assets"
    bl_label = "Export RTFX Node Group Assets"
    bl_options = {"REGISTER"}

    directory: bpy.props.StringProperty(
        name="Folder", description="Asset library folder to write the node groups into",
        subtype="DIR_PATH",
    )
    overwrite: bpy.props.BoolProperty(
        name="Overwrite", default=False,
        description="Replace an RTFX asset library already in the folder",
    )

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        if not self.directory:
            self.report({"ERROR"}, "Choose a folder for the asset library")
            return {"CANCELLED"}
        folder = bpy.path.abspath(self.directory)
        if os.path.lexists(os.path.join(folder, LIBRARY_FILE)) and not self.overwrite:
            self.report({"ERROR"}, f"{folder} already holds an RTFX asset library "
                        f"({LIBRARY_FILE}); tick Overwrite to replace it")
            return {"CANCELLED"}
        try:
            result = export_library(folder)
        except (ValueError, RuntimeError, OSError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"{len(result['groups'])} RTFX node groups -> {result['blend']}")
        return {"FINISHED"}


def _menu(self, context):
    self.layout.operator(RTFX_OT_export_assets.bl_idname, text="RTFX Node Group Assets")


register, unregister = registrar((RTFX_OT_export_assets,), menus={"TOPBAR_MT_file_export": _menu})
