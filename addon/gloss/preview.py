"""A contact sheet of box mips against gloss mips: each level looked up bilinearly at
level 0's texel centres (what a blurry reflection that uses that level sees), box mips
on the top row and gloss mips below, levels left to right. Pure numpy."""

import numpy as np

from ..core import gloss

#: Black gap between tiles, pixels.
GAP = 4


def magnified(level, height, width, *, environment):
    """``level`` looked up at the texel centres of a ``height x width`` image."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    uu, vv = np.meshgrid(u, v)
    return gloss.lookup(level, uu, vv, environment=environment)


def sheet(pixels, levels, *, spread=1.0, environment=True, tile_width=256):
    """The sheet as ``(H, W, 4)`` RGBA in [0, 1) (tone-mapped ``x / (1 + x)``): box mips
    above, gloss mips below, one column per level in ``levels`` (whole numbers >= 1),
    each tile ``tile_width`` wide. Levels past the last one are left out."""
    rgb = np.asarray(pixels, np.float32)[..., :3]
    h, w = rgb.shape[:2]
    box = gloss.box_mips(rgb, environment=environment)
    glossy = gloss.gloss_mips(rgb, spread=spread, environment=environment)
    levels = [n for n in levels if 1 <= n < len(box)]
    if not levels:
        raise ValueError(f"preview: the image has no levels among {list(levels)}")
    tw = min(tile_width, w)
    th = max(1, round(tw * h / w))
    rows = []
    for mips in (box, glossy):
        tiles = [magnified(mips[n], th, tw, environment=environment) for n in levels]
        gap = np.zeros((th, GAP, 3), np.float32)
        rows.append(np.concatenate(sum(([t, gap] for t in tiles), [])[:-1], axis=1))
    gap = np.zeros((GAP, rows[0].shape[1], 3), np.float32)
    # Row 0 is the bottom: gloss below, box above.
    out = np.concatenate([rows[1], gap, rows[0]], axis=0)
    out = np.maximum(out, 0.0)
    out = out / (1.0 + out)  # x / (1 + x): HDR lights keep their shape instead of clipping
    return np.concatenate([out, np.ones(out.shape[:2] + (1,), np.float32)], axis=2)
