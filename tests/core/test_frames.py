import pytest

from addon.passes import frames as fr


def test_single_range_and_list():
    assert fr.parse_frames("12") == [12]
    assert fr.parse_frames("1-5") == [1, 2, 3, 4, 5]
    assert fr.parse_frames("8-10, 1,3-4,9") == [1, 3, 4, 8, 9, 10]
    assert fr.parse_frames("-3--1,0") == [-3, -2, -1, 0]
    assert fr.parse_frames("7-7") == [7]


@pytest.mark.parametrize("text", ["", " ", "a", "1-", "-", "5-1", "1..3", "1-2-3", "1,,2", "2.5"])
def test_bad_frames_raise_naming_the_argument(text):
    with pytest.raises(ValueError, match="frames"):
        fr.parse_frames(text)


def test_frame_limit():
    with pytest.raises(ValueError, match="outside"):
        fr.parse_frames("1-2000000")


def test_parse_chunk():
    assert fr.parse_chunk("1/1") == (1, 1)
    assert fr.parse_chunk(" 3 / 8 ") == (3, 8)
    for bad in ("0/4", "5/4", "1/0", "x/2", "1", "1/2/3", "-1/2", ""):
        with pytest.raises(ValueError, match="chunk"):
            fr.parse_chunk(bad)


@pytest.mark.parametrize("n_frames", [0, 1, 2, 7, 10, 240, 241])
@pytest.mark.parametrize("count", [1, 2, 3, 8, 16])
def test_chunks_cover_every_frame_once_in_order(n_frames, count):
    frames = list(range(100, 100 + n_frames))
    pieces = [fr.chunk(frames, i, count) for i in range(1, count + 1)]
    joined = [f for p in pieces for f in p]
    assert joined == frames  # no overlap, no gap, order kept
    sizes = [len(p) for p in pieces]
    assert max(sizes) - min(sizes) <= 1


def test_chunk_of_sparse_list_is_contiguous_in_the_list():
    frames = fr.parse_frames("1-3,10,20-21")
    assert fr.chunk(frames, 1, 2) == [1, 2, 3]
    assert fr.chunk(frames, 2, 2) == [10, 20, 21]
    assert fr.chunk(frames, 3, 4) == [10]


def test_chunk_rejects_bad_index():
    with pytest.raises(ValueError, match="chunk"):
        fr.chunk([1, 2], 3, 2)


def test_missing(tmp_path):
    (tmp_path / "f_0002.png").write_bytes(b"x")
    (tmp_path / "f_0004.png").mkdir()  # a folder is not a finished frame
    path_of = lambda f: str(tmp_path / f"f_{f:04d}.png")  # noqa: E731
    assert fr.missing([1, 2, 3, 4], path_of) == [1, 3, 4]
