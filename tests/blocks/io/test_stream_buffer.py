"""lsl_in's buffer rules, sample by sample, with no network: take the oldest rows, fill what has
not arrived (hold / zeros) without consuming the stream, drop the oldest beyond the backlog."""
import numpy as np
import pytest

from blocks.io.stream_buffer import StreamBuffer


def rows(first, count, width=2):
    """Rows whose values say which stream sample they are: [j, -j]."""
    j = np.arange(first, first + count, dtype=float)
    return np.c_[j, -j][:, :width]


def test_a_frame_takes_the_oldest_rows_in_arrival_order():
    buffer = StreamBuffer(2, capacity=4)
    buffer.push(rows(0, 3))
    buffer.push(rows(3, 5))            # beyond the first capacity: it grows
    out, missing = buffer.take(6, "hold")
    assert missing == 0 and out.tolist() == rows(0, 6).tolist()
    out, missing = buffer.take(2, "hold")
    assert missing == 0 and out.tolist() == rows(6, 2).tolist() and len(buffer) == 0


@pytest.mark.parametrize("fill, expect", [("hold", [4.0, -4.0]), ("zeros", [0.0, 0.0])])
def test_missing_rows_are_filled_and_counted(fill, expect):
    buffer = StreamBuffer(2)
    buffer.push(rows(0, 5))
    out, missing = buffer.take(8, fill)
    assert missing == 3
    assert out[:5].tolist() == rows(0, 5).tolist()
    assert out[5:].tolist() == [expect] * 3


def test_hold_before_the_first_sample_is_zeros():
    out, missing = StreamBuffer(3).take(2, "hold")
    assert missing == 2 and not out.any()


def test_filled_rows_do_not_consume_the_stream_late_samples_come_next():
    buffer = StreamBuffer(2)
    buffer.push(rows(0, 2))
    buffer.take(4, "hold")                  # 2 real, 2 held
    buffer.push(rows(2, 4))                 # the late ones arrive
    out, missing = buffer.take(4, "hold")
    assert missing == 0 and out[:, 0].tolist() == [2, 3, 4, 5]


def test_the_backlog_rule_drops_the_oldest_beyond_the_limit():
    buffer = StreamBuffer(2)
    buffer.push(rows(0, 10))
    assert buffer.drop_oldest_beyond(3) == 7
    assert buffer.drop_oldest_beyond(3) == 0
    out, _ = buffer.take(3, "hold")
    assert out[:, 0].tolist() == [7, 8, 9]


def test_a_fast_source_keeps_the_delay_bounded():
    """A source 10 % fast: 11 samples arrive per 10 taken; with a limit of 5 the backlog never
    exceeds it, every sample out is a stream sample in order, and the surplus is counted."""
    buffer = StreamBuffer(1)
    arrived = dropped = 0
    taken = []
    for _ in range(100):
        buffer.push(np.arange(arrived, arrived + 11, dtype=float)[:, None])
        arrived += 11
        out, missing = buffer.take(10, "hold")
        assert missing == 0
        taken += out[:, 0].tolist()
        dropped += buffer.drop_oldest_beyond(5)
        assert len(buffer) <= 5
    assert np.all(np.diff(taken) >= 1) and len(taken) == 1000
    assert dropped == arrived - 1000 - len(buffer)


def test_keep_newest_skips_what_came_before():
    buffer = StreamBuffer(2)
    buffer.push(rows(0, 7))
    assert buffer.keep_newest(3) == 4
    assert buffer.take(3, "hold")[0][:, 0].tolist() == [4, 5, 6]


def test_integer_and_float32_samples_keep_their_exact_values():
    buffer = StreamBuffer(3)
    ints = np.array([[-2 ** 31, 2 ** 31 - 1, 7]], dtype=np.int32)
    floats = np.array([[np.float32(1 / 3), np.float32(-1e-30), np.float32(3e38)]], dtype=np.float32)
    buffer.push(ints)
    buffer.push(floats)
    out, _ = buffer.take(2, "hold")
    assert out[0].tolist() == ints[0].astype(float).tolist()
    assert out[1].tobytes() == floats[0].astype(np.float64).tobytes()
