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


@pytest.mark.parametrize("text", ["1_0", "\u0661\u0662", "\uff11-\uff13", "1-1_0", "+3"])
def test_frames_are_plain_ascii_decimals(text):
    with pytest.raises(ValueError, match="frames: cannot read"):
        fr.parse_frames(text)


@pytest.mark.parametrize("text, value", [("12", 12), (" -3 ", -3), ("+4", 4)])
def test_integer_options(text, value):
    assert fr.integer(text) == value


@pytest.mark.parametrize("text", ["1_0", "\u0661", "1.0", "", "1e3", "9" * 40])
def test_integer_options_refuse(text):
    with pytest.raises(ValueError, match="whole number"):
        fr.integer(text)


def test_render_arguments_negative_frames_and_empty_frames():
    """The README's ``--frames -5--1`` reaches the frame parser (argparse alone takes
    it for an option); ``--frames ""`` is refused, not read as every frame."""
    from addon import cli
    from addon.passes import cli_render

    parser = cli._Parser(prog="render")
    cli_render.add_arguments(parser)

    def parse(*argv):
        return cli_render.check_arguments(parser.parse_args(cli._join_dash_values(list(argv))))

    assert parse("s.blend", "--frames", "-5--1")[0] == [-5, -4, -3, -2, -1]
    assert parse("s.blend", "--frame", "-2")[0] == [-2]
    assert parse("s.blend")[0] is None  # no --frames: the scene's range
    for bad, says in ((["--frames", ""], "frames: expected a frame"),
                      (["--frames", "1_0"], "cannot read '1_0'"),
                      (["--frame", "1_0"], "invalid integer value"),
                      (["--samples", "\u0661"], "invalid integer value"),
                      (["--resolution", "\u0661\u0660x10"], "--resolution")):
        with pytest.raises(cli.UsageError, match=says):
            parse("s.blend", *bad)
