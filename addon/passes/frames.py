"""Frame lists for batch renders: range parsing, farm chunks, resuming.

Pure Python (no bpy), so farm tools and tests can use it anywhere.

- :func:`parse_frames` reads ``"12"``, ``"1-240"``, ``"1-10,20,30-40"`` (negative
  frames allowed: ``"-5--1"``) into a sorted list without repeats. Frame order is
  the order effects with memory (afterimages) see the frames in.
- :func:`parse_chunk` / :func:`chunk` split a frame list into N contiguous pieces
  without overlap and without gaps, so N farm machines given ``--chunk 1/N`` ...
  ``--chunk N/N`` cover every frame exactly once. Contiguous pieces keep each
  machine's afterimage history continuous inside its piece.
- :func:`missing` keeps the frames whose output file does not exist yet
  (``--skip-existing``): because every output is written to a temporary name and
  renamed when complete, an existing file is always a finished frame.
"""

import os
import re

# ASCII digits only: int() would also take "1_0" and other scripts' digits.
_ITEM = re.compile(r"\s*(-?[0-9]+)\s*(?:-\s*(-?[0-9]+)\s*)?", re.ASCII)
MAX_FRAMES = 1_048_574  # Blender's frame limit (MAXFRAME)


def parse_frames(text):
    """Frames named by ``text`` as a sorted list of distinct ints.

    ``text``: comma-separated items, each a frame ``N`` or an inclusive range
    ``A-B`` with ``A <= B``. Raises ValueError naming the bad item.
    """
    if not isinstance(text, str) or not text.strip():
        raise ValueError("frames: expected a frame or range such as 12, 1-240 or 1-10,20")
    frames = set()
    for item in text.split(","):
        m = _ITEM.fullmatch(item)
        if not m:
            raise ValueError(f"frames: cannot read {item.strip()!r} (use N or A-B, e.g. 1-240)")
        start = int(m.group(1))
        end = int(m.group(2)) if m.group(2) is not None else start
        if end < start:
            raise ValueError(f"frames: range {item.strip()!r} ends before it starts")
        for f in (start, end):
            if abs(f) > MAX_FRAMES:
                raise ValueError(f"frames: {f} is outside [-{MAX_FRAMES}, {MAX_FRAMES}]")
        frames.update(range(start, end + 1))
    return sorted(frames)


def parse_frame(text):
    """One frame ``"N"`` (``"-5"`` too) as an int; ValueError otherwise."""
    m = re.fullmatch(r"\s*(-?[0-9]+)\s*", text or "", re.ASCII)
    if not m:
        raise ValueError(f"frame: expected a whole number such as 12, got {text!r}")
    return parse_frames(m.group(1))[0]


def integer(text):
    """A plain ASCII whole number ``"12"`` (``"-3"``) as an int, for command-line
    options; ValueError for ``"1_0"``, ``"1.0"``, other scripts' digits."""
    m = re.fullmatch(r"\s*([+-]?[0-9]+)\s*", text or "", re.ASCII)
    if not m or len(m.group(1)) > 18:
        raise ValueError(f"expected a whole number such as 12, got {text!r}")
    return int(m.group(1))


def parse_chunk(text):
    """``"I/N"`` -> ``(I, N)`` with ``1 <= I <= N``; ValueError otherwise."""
    m = re.fullmatch(r"\s*([0-9]+)\s*/\s*([0-9]+)\s*", text or "", re.ASCII)
    if not m:
        raise ValueError(f"chunk: expected I/N such as 2/8, got {text!r}")
    index, count = int(m.group(1)), int(m.group(2))
    if count < 1 or not 1 <= index <= count:
        raise ValueError(f"chunk: need 1 <= I <= N, got {index}/{count}")
    return index, count


def chunk(frames, index, count):
    """Piece ``index`` (1-based) of ``count`` contiguous pieces of ``frames``.

    Piece sizes differ by at most one frame; pieces never overlap and together
    hold every frame in order. With more pieces than frames some are empty.
    """
    if count < 1 or not 1 <= index <= count:
        raise ValueError(f"chunk: need 1 <= I <= N, got {index}/{count}")
    frames = list(frames)
    n = len(frames)
    return frames[(index - 1) * n // count : index * n // count]


def missing(frames, path_of):
    """Frames whose output ``path_of(frame)`` is not an existing file."""
    return [f for f in frames if not os.path.isfile(path_of(f))]
