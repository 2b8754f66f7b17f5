"""Which channels of an OpenEXR file are which pass, the naming of every renderer
RTFX recognises, and the display window as the frame: all without Blender (the
files are ZIP-compressed, which numpy decodes)."""

import numpy as np
import pytest

from addon.passes import exr_check, exr_layers
from addon.passes.exr_check import ExrError
from addon.passes.read import FAR, read_exr
from tests.exr_files import Part, write_exr

H, W = 6, 8


def _plane(value, shape=(H, W)):
    return np.full(shape, value, np.float32)


def _rgba(prefix="", value=0.5):
    return {f"{prefix}{c}": _plane(value + i * 0.1) for i, c in enumerate("RGBA")}


def _select(tmp_path, parts, needed=("image", "depth"), multiview=None, **choice):
    path = write_exr(tmp_path / "f.exr", parts, multiview=multiview)
    return exr_layers.select(exr_check.check(path), list(needed), **choice)


def _channels(selection):
    return {k: (v.part, v.channels) for k, v in selection.sources.items()}


@pytest.mark.parametrize("channels, depth", [
    ({**_rgba(), "Z": _plane(3)}, "Z"),  # Blender single-layer RGBA + Z, most renderers
    ({**_rgba(), "depth.Z": _plane(3)}, "depth.Z"),  # Nuke
    ({**_rgba(), "Depth.V": _plane(3)}, "Depth.V"),
    ({**_rgba(), "VRayZDepth.R": _plane(3)}, "VRayZDepth.R"),  # a lone channel in a depth layer
    ({**_rgba("ViewLayer.Combined."), "ViewLayer.Depth.Z": _plane(3)}, "ViewLayer.Depth.Z"),
    ({**_rgba(), "diffuse.R": _plane(1), "diffuse.G": _plane(1), "diffuse.B": _plane(1),
      "Z": _plane(3)}, "Z"),  # Arnold: root beauty, AOV layers
])
def test_depth_under_the_usual_names(tmp_path, channels, depth):
    sel = _select(tmp_path, Part(channels))
    assert sel.sources["depth"].channels == [depth]
    assert sel.sources["image"].rule == "rgba"


def test_root_beauty_wins_over_layers_with_rgb(tmp_path):
    channels = {**_rgba(), **_rgba("CryptoObject00."), **_rgba("specular.")}
    sel = _select(tmp_path, Part(channels), needed=["image"])
    assert sel.sources["image"].channels == ["R", "G", "B", "A"]


def test_blender_view_layers_default_first_and_chosen(tmp_path):
    channels = {**_rgba("Alpha Layer.Combined.", 0.2), "Alpha Layer.Depth.Z": _plane(1),
                **_rgba("Beta.Combined.", 0.7), "Beta.Depth.Z": _plane(2),
                **_rgba("Composite.Combined.", 0.9)}
    first = _select(tmp_path, Part(channels))
    assert _channels(first)["depth"] == (0, ["Alpha Layer.Depth.Z"])
    beta = _select(tmp_path, Part(channels), layer="Beta")
    assert beta.sources["image"].channels[0] == "Beta.Combined.R"
    assert beta.sources["depth"].channels == ["Beta.Depth.Z"]  # the chosen layer's own


def test_multiview_single_part_left_by_default(tmp_path):
    channels = {**_rgba(value=0.1), **_rgba("left.", 0.3), **_rgba("right.", 0.6),
                "Z": _plane(5), "left.Z": _plane(4)}
    views = ["center", "left", "right"]
    sel = _select(tmp_path, Part(channels), multiview=views)
    assert _channels(sel) == {"image": (0, ["left.R", "left.G", "left.B", "left.A"]),
                              "depth": (0, ["left.Z"])}
    assert "view 'left' of center, left, right" in sel.notes
    centre = _select(tmp_path, Part(channels), multiview=views, view="center")
    assert _channels(centre)["image"] == (0, ["R", "G", "B", "A"])
    right = _select(tmp_path, Part(channels), multiview=views, needed=["image"], view="right")
    assert _channels(right)["image"][1][0] == "right.R"
    with pytest.raises(ExrError, match="--view 'middle': the file has views center, left, right"):
        _select(tmp_path, Part(channels), multiview=views, view="middle")


def _stereo_parts():
    return [Part(_rgba(value=0.2), name="rgba_right", view="right"),
            Part({"Z": _plane(7)}, name="depth_left", view="left"),
            Part(_rgba(value=0.4), name="rgba_left", view="left"),
            Part({"Z": _plane(8)}, name="depth_right", view="right")]


def test_multipart_stereo(tmp_path):
    sel = _select(tmp_path, _stereo_parts())
    assert _channels(sel) == {"image": (2, ["R", "G", "B", "A"]), "depth": (1, ["Z"])}
    right = _select(tmp_path, _stereo_parts(), view="right")
    assert _channels(right) == {"image": (0, ["R", "G", "B", "A"]), "depth": (3, ["Z"])}
    by_part = _select(tmp_path, _stereo_parts(), needed=["image"], part="rgba_right")
    assert by_part.view == "right"
    assert _channels(_select(tmp_path, _stereo_parts(), needed=["image"], part="2"))["image"][0] == 2
    with pytest.raises(ExrError, match="--part '9': the file has parts 0 'rgba_right'"):
        _select(tmp_path, _stereo_parts(), part="9")


def test_a_missing_pass_lists_what_the_file_has(tmp_path):
    channels = {**_rgba(), **_rgba("CryptoObject."), "N.X": _plane(0), "N.Y": _plane(0),
                "N.Z": _plane(1)}
    with pytest.raises(ExrError) as info:
        _select(tmp_path, Part(channels))
    text = str(info.value)
    assert "f.exr: no depth pass found, which the chain needs" in text
    assert "root (A,B,G,R; part 0); CryptoObject (A,B,G,R; part 0); N (X,Y,Z; part 0)" in text
    normal = _select(tmp_path, Part(channels), needed=["image", "normal"])
    assert normal.sources["normal"].channels == ["N.X", "N.Y", "N.Z"]
    with pytest.raises(ExrError, match="rtfx_luminance AOV"):
        _select(tmp_path, Part(channels), needed=["glare_weight"])
    with pytest.raises(ExrError, match="--layer 'beauty': not in the file"):
        _select(tmp_path, Part(channels), layer="beauty")


def test_aov_of_the_chosen_view_layer(tmp_path):
    channels = {**_rgba("VL.Combined."), "VL.rtfx_luminance.X": _plane(2),
                "Other.rtfx_luminance.X": _plane(3)}
    sel = _select(tmp_path, Part(channels), needed=["image", "glare_weight"])
    assert sel.sources["glare_weight"].channels == ["VL.rtfx_luminance.X"]


@pytest.mark.parametrize("channels, rule, note", [
    ({"Y": _plane(0.3)}, "grey", "single channel 'Y' read as grey (R = G = B = Y)"),
    ({"G": _plane(0.3)}, "grey", "single channel 'G' read as grey (R = G = B = G)"),
    ({"Y": _plane(0.3), "A": _plane(1)}, "grey", "read as grey"),
    ({"R": _plane(0.1), "G": _plane(0.2), "B": _plane(0.3)}, "rgb", None),
])
def test_colour_rules(tmp_path, channels, rule, note):
    sel = _select(tmp_path, Part(channels), needed=["image"])
    assert sel.sources["image"].rule == rule
    assert (note is None and not sel.notes) or any(note in n for n in sel.notes)


def test_luminance_chroma_is_refused(tmp_path):
    with pytest.raises(ExrError, match="luminance/chroma channels"):
        _select(tmp_path, Part({"Y": _plane(1), "RY": _plane(0), "BY": _plane(0)}),
                needed=["image"])


# --- the display window is the frame ----------------------------------------------------

def test_data_window_placed_in_the_display_window(tmp_path):
    colour = {c: np.arange(12, dtype=np.float32).reshape(3, 4) + i for i, c in enumerate("RGB")}
    colour["Z"] = _plane(2.5, (3, 4))
    path = write_exr(tmp_path / "crop.exr", Part(colour, data_origin=(5, 2),
                                                 display=(0, 0, 11, 7)))
    passes, _ = read_exr(path, ["image", "depth"])
    image, depth = passes["image"][::-1], passes["depth"][::-1]  # top row first, as the file
    assert image.shape == (8, 12, 4) and depth.shape == (8, 12)
    np.testing.assert_array_equal(image[2:5, 5:9, 0], colour["R"])
    assert image[2:5, 5:9, 3].min() == 1  # no alpha channel: opaque where there are pixels
    outside = np.ones((8, 12), bool)
    outside[2:5, 5:9] = False
    assert image[outside].max() == 0  # nothing there: colour and alpha 0
    assert (depth[outside] == FAR).all() and (depth[2:5, 5:9] == 2.5).all()


def test_overscan_and_a_display_window_away_from_the_origin(tmp_path):
    colour = {c: np.arange(100, dtype=np.float32).reshape(10, 10) for c in "RGBA"}
    # data (-2, -2)-(7, 7); display (1, 1)-(4, 3): a 4x3 frame cut from the middle
    path = write_exr(tmp_path / "over.exr", Part(colour, data_origin=(-2, -2),
                                                 display=(1, 1, 4, 3)))
    image = read_exr(path, ["image"])[0]["image"][::-1]
    assert image.shape == (3, 4, 4)
    np.testing.assert_array_equal(image[..., 0], colour["R"][3:6, 3:7])


@pytest.mark.parametrize("size", [(1, 1), (2, 2), (1, 4000), (4000, 1)])
def test_tiny_and_thin_sizes_read_as_they_are(tmp_path, size):
    path = write_exr(tmp_path / "t.exr", Part(_rgba_shape(size)))
    image = read_exr(path, ["image"])[0]["image"]
    assert image.shape == (*size, 4)


def _rgba_shape(shape):
    return {c: np.full(shape, 0.25, np.float32) for c in "RGBA"}
