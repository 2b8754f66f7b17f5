"""The band thread pool: the same result for any number of threads, and a clear
error for a bad RTFX_THREADS."""

import numpy as np
import pytest

from addon.core import dof, filters, glare, image, threads, water
from addon.dev.bench.dof import SETTINGS, scene


def _results():
    rgb, depth = scene(90, 160)
    rgba = np.concatenate([rgb, np.full(rgb.shape[:2] + (1,), 0.5, np.float32)], 2)
    return {
        "glare": glare.apply(rgba, {}),
        "dof": dof.apply(rgba, {"depth": depth}, **SETTINGS),
        # Blur levels on three octaves (the planes, the fused tail) and the near layer.
        "dof, wide blur": dof.apply(rgba[:88], {"depth": depth[:88]},
                                    **dict(SETTINGS, max_blur=0.08), near_blur=1.0),
        "kawase planes": image.kawase_planes(np.moveaxis(rgba, 2, 0).copy(), 1),
        "edges": filters.apply_edges(rgba, {}, thickness=0.02),
        "kawase": image.kawase_pass(rgba, 2, edge="wrap"),
        "normals": water.normals(rgb[..., 0] * 3.0, strength=2.0),
        "water step": water.Water(90, 160, seed=4).rain(40.0, size=3.0, amount=1.0)
        .step(water.FLUSH_EVERY + 1).h,
    }


def test_any_thread_count_gives_the_same_result_bit_for_bit(monkeypatch):
    # Small bands so that every fast path has many bands to share out.
    monkeypatch.setattr(filters, "BAND_ROWS", 4)
    monkeypatch.setattr(image, "KAWASE_BAND_BYTES", 1)
    monkeypatch.setattr(glare, "BAND", 3)
    monkeypatch.setattr(glare, "UP_BAND", 5)
    monkeypatch.setattr(dof, "TAIL_BAND", 2)
    monkeypatch.setattr(dof, "NEAR_BAND", 2)
    monkeypatch.setattr(dof, "HALVE_BAND", 1)
    monkeypatch.setattr(dof, "COC_BAND_BYTES", 1)
    monkeypatch.setattr(dof, "CHECK_BAND_BYTES", 1)
    monkeypatch.setattr(dof, "WEIGHT_BAND_BYTES", 1)
    monkeypatch.setattr(dof, "MAGNITUDE_BAND_BYTES", 1)
    monkeypatch.setattr(water, "NORMAL_BAND_BYTES", 1)
    monkeypatch.setattr(water, "BAND_BYTES", 1)
    monkeypatch.setenv(threads.ENV, "1")
    one = _results()
    for count in ("2", "5"):
        monkeypatch.setenv(threads.ENV, count)
        assert threads.thread_count() == int(count)
        for name, got in _results().items():
            assert np.array_equal(got, one[name]), (name, count)


def test_thread_count_from_the_environment(monkeypatch):
    monkeypatch.delenv(threads.ENV, raising=False)
    assert threads.thread_count() >= 1
    monkeypatch.setenv(threads.ENV, " 3 ")
    assert threads.thread_count() == 3
    for bad in ("0", "-2", "two", "1.5"):
        monkeypatch.setenv(threads.ENV, bad)
        with pytest.raises(ValueError, match="RTFX_THREADS"):
            threads.thread_count()


def test_a_failing_band_raises_in_the_caller(monkeypatch):
    monkeypatch.setenv(threads.ENV, "2")

    def work(start):
        if start == 3:
            raise ArithmeticError("band 3")

    with pytest.raises(ArithmeticError, match="band 3"):
        threads.run_bands(work, range(6))


def test_scratch_is_reused_per_thread_and_name(monkeypatch):
    a = threads.scratch("test a", (4, 5))
    assert a.shape == (4, 5) and a.dtype == np.float32
    assert np.shares_memory(threads.scratch("test a", (2, 3)), a)  # smaller: same memory
    assert not np.shares_memory(threads.scratch("test b", (4, 5)), a)
    assert threads.scratch("test a", (4, 5), np.bool_).dtype == np.bool_
    assert threads.scratch("test a", (40, 50)).shape == (40, 50)  # grows when needed
    mine = threads.scratch("test a", (40, 50))
    monkeypatch.setenv(threads.ENV, "2")
    seen = []
    threads.run_bands(lambda start: seen.append(threads.scratch("test a", (40, 50))), range(2))
    assert all(not np.shares_memory(s, mine) for s in seen)


def test_temporaries_are_kept_per_thread_up_to_a_size(monkeypatch):
    monkeypatch.setattr(threads, "TEMPORARY_BYTES", 4000)
    small = threads.temporary("test t", (10, 100))  # 4000 bytes: kept
    assert np.shares_memory(threads.temporary("test t", (5, 100)), small)
    big = threads.temporary("test t", (10, 101))  # larger: a new array each time
    assert big.shape == (10, 101) and not np.shares_memory(big, small)
    assert not np.shares_memory(threads.temporary("test t", (10, 101)), big)


def test_release_gives_back_every_threads_buffers(monkeypatch):
    monkeypatch.setenv(threads.ENV, "2")
    kept = []
    threads.run_bands(lambda start: kept.append(threads.scratch("test r", (64, 64))), range(4))
    mine = threads.scratch("test r", (64, 64))
    assert np.shares_memory(threads.scratch("test r", (64, 64)), mine)
    threads.release()
    assert threads._stores == {}  # no thread holds a buffer now
    again = threads.scratch("test r", (64, 64))
    assert again.shape == (64, 64) and not np.shares_memory(again, mine)


def test_map_in_order_yields_every_result_in_order_and_raises_a_tasks_error(monkeypatch):
    import time

    def slow_first(i):
        if i == 0:
            time.sleep(0.05)  # the pool finishes later items first
        if i == 7:
            raise ValueError("item 7")
        return i * i

    for count in ("1", "3"):
        monkeypatch.setenv(threads.ENV, count)
        assert list(threads.map_in_order(slow_first, range(7))) == [i * i for i in range(7)]
        with pytest.raises(ValueError, match="item 7"):
            list(threads.map_in_order(slow_first, range(9)))
