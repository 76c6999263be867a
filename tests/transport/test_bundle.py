"""Tap bundles: a node's collected frames of several windows in one message
(pipeline/transport/bundle.py), and the collector's check of each frame in one
(pipeline/transport/checks.py EntryCheck) against the full frame check it stands in for."""
import numpy as np
import pytest

from pipeline.frames import FLAG_LAST, HEADER_SIZE, decode, encode
from pipeline.transport.bundle import BundleError, decode_bundle, encode_bundle, entry_prefix

CHAIN = "tests/transport/graphs/chain3.yaml"


def frames_of(windows, width=1, rate=1000.0, rows=10, dtype=np.float64):
    rng = np.random.default_rng(len(windows) * width)
    return [encode(w, w * rows, rate, rng.normal(size=(rows, width)).astype(dtype)) for w in windows]


def test_a_bundle_gives_back_every_frame_byte_for_byte():
    entries = [(entry_prefix("a.out"), frames_of(range(3, 8))),
               (entry_prefix("left.env.y"), frames_of(range(3, 8), width=4)),
               (entry_prefix("ä.out"), frames_of([3]))]
    message = encode_bundle(3, entries)
    first, decoded = decode_bundle(message)
    assert first == 3
    assert [name for name, _ in decoded] == ["a.out", "left.env.y", "ä.out"]
    for (_, frames), (_, spans) in zip(entries, decoded):
        assert [message[offset:offset + length] for offset, length in spans] == frames


def test_every_truncation_and_foreign_message_is_a_bundle_error():
    message = encode_bundle(0, [(entry_prefix("a.out"), frames_of(range(2))),
                                (entry_prefix("b.out"), frames_of(range(2)))])
    for cut in range(len(message)):
        with pytest.raises(BundleError):
            decode_bundle(message[:cut])
    with pytest.raises(BundleError, match="bytes after the last"):
        decode_bundle(message + b"\0")
    with pytest.raises(BundleError, match="not a rehabflow tap bundle"):
        decode_bundle(b"RFfr" + message[4:])
    with pytest.raises(BundleError, match="version 9"):
        decode_bundle(message[:4] + (9).to_bytes(2, "little") + message[6:])
    bad_name = bytearray(message)
    bad_name[18] = 0xFF                      # the first byte of the name "a.out"
    with pytest.raises(BundleError, match="not UTF-8"):
        decode_bundle(bytes(bad_name))


@pytest.fixture
def collected():
    """The plan of chain3, the collector's input for its first signal, the EntryCheck of that
    input, and the rejections it makes (with what they said)."""
    from pipeline.compiler import Port
    from pipeline.transport import keys
    from pipeline.transport.checks import EntryCheck, Rejections
    from pipeline.transport.plan import RunPlan
    from pipeline.transport.ports import InputPort
    from pipeline.validation import load_model
    model = load_model(CHAIN)
    sig = model.signals()[0]
    block = model.blocks[sig[0]]
    plan = RunPlan(model, "bundles", 8, 200)
    port = Port(sig, block.out_widths[sig[1]], block.out_dtypes[sig[1]], model.ratio(sig[0]), frame_var="",
                counter=-1)
    producer = plan.producer[sig]
    inp = InputPort(port, 0, f"{sig[0]}.{sig[1]}", producer, model.signal_rate(sig),
                    np.dtype(block.out_dtypes[sig[1]]), keys.attachment(plan.session, producer))
    said = []
    return plan, inp, EntryCheck(plan, inp, {}), Rejections(said.append), said


def window_frame(plan, inp, window, flags=0, rows=None, **change):
    first, count = plan.window_rows(window, inp.ratio)
    data = np.arange(first, first + (count if rows is None else rows), dtype=inp.dtype).reshape(-1, 1)
    values = {"seq": window, "first": first, "rate": inp.rate, "data": data, "flags": flags, **change}
    return encode(**values)


def test_a_frame_as_its_window_needs_is_taken_without_a_copy(collected):
    plan, inp, entry, rejections, said = collected
    message = window_frame(plan, inp, 3)
    frame = entry.frame(message, 0, len(message), inp.attachment, rejections)
    expected = decode(message)
    assert frame.seq == 3 and frame.first == expected.first and np.array_equal(frame.data, expected.data)
    assert frame.data.base is not None and not frame.data.flags.writeable     # a view of the message
    assert said == []


@pytest.mark.parametrize("what, change, reason", [
    ("another producer", {}, "produces it"),
    ("another width", {"data": np.zeros((8, 2))}, "of width 2"),
    ("another rate", {"rate": 123.0}, "123 Hz"),
    ("samples of another window", {"first": 0}, "that window holds"),
    ("a window past the run", {"seq": 10_000}, "the run has"),
])
@pytest.mark.parametrize("taker", ["collector", "node"])
def test_any_other_frame_is_rejected_with_the_full_checks_reason(collected, what, change, reason, taker):
    plan, inp, entry, rejections, said = collected
    message = window_frame(plan, inp, 3, **change)
    attachment = b"rf1 bundles intruder" if what == "another producer" else inp.attachment
    if taker == "collector":
        assert entry.frame(message, 0, len(message), attachment, rejections) is None
    else:
        assert entry.arrived(message, attachment, rejections) is None
    assert rejections.count == 1 and reason in said[0]


def test_a_node_takes_a_frame_with_its_samples_left_in_the_message(collected):
    """A node's input (EntryCheck.arrived) copies the samples as bytes from the message, after
    the header; a shortened last frame goes through the full check and is taken the same way."""
    plan, inp, entry, rejections, said = collected
    message = window_frame(plan, inp, 3)
    arrived = entry.arrived(message, inp.attachment, rejections)
    expected = decode(message)
    assert (arrived.seq, arrived.first, arrived.count, arrived.flags) == (3, expected.first, expected.count, 0)
    samples = np.frombuffer(arrived.payload, inp.dtype, offset=HEADER_SIZE).reshape(arrived.count, -1)
    assert np.array_equal(samples, expected.data)
    assert np.array_equal(arrived.last_row(inp), expected.data[-1])
    inp.last_seq = 5
    last = window_frame(plan, inp, 6, flags=FLAG_LAST, rows=3)
    arrived = entry.arrived(last, inp.attachment, rejections)
    assert arrived.count == 3 and arrived.flags & FLAG_LAST
    assert np.array_equal(arrived.last_row(inp), decode(last).data[-1])
    assert said == []


def test_an_old_window_is_rejected_and_a_shortened_last_frame_taken(collected):
    plan, inp, entry, rejections, said = collected
    inp.last_seq = 5
    old = window_frame(plan, inp, 5)
    assert entry.frame(old, 0, len(old), inp.attachment, rejections) is None and "out of order" in said[0]
    last = window_frame(plan, inp, 6, flags=FLAG_LAST, rows=3)
    frame = entry.frame(last, 0, len(last), inp.attachment, rejections)
    assert frame is not None and frame.count == 3 and frame.flags & FLAG_LAST


def test_a_frame_inside_a_bundle_is_checked_where_it_lies(collected):
    plan, inp, entry, rejections, said = collected
    frames = [window_frame(plan, inp, w) for w in range(4)]
    message = encode_bundle(0, [(entry_prefix(inp.name), frames)])
    _, [(name, spans)] = decode_bundle(message)
    taken = []
    for offset, length in spans:
        frame = entry.frame(message, offset, length, inp.attachment, rejections)
        inp.last_seq = frame.seq
        taken.append(frame)
    assert name == inp.name and [f.seq for f in taken] == [0, 1, 2, 3] and said == []
    assert np.array_equal(np.concatenate([f.data for f in taken]),
                          np.concatenate([decode(f).data for f in frames]))


def bundled(plan, inp, windows, changes_at=None):
    """A bundle of `inp`'s frames of these windows (changes_at: i -> header changes of the
    i-th frame), and the spans of its frames."""
    changes_at = changes_at or {}
    frames = [window_frame(plan, inp, w, **changes_at.get(i, {})) for i, w in enumerate(windows)]
    message = encode_bundle(windows[0], [(entry_prefix(inp.name), frames)])
    _, [(_, spans)] = decode_bundle(message)
    return message, spans, frames


def test_an_even_run_is_taken_at_once_as_the_frames_one_by_one(collected):
    plan, inp, entry, rejections, said = collected
    inp.last_seq = 1
    message, spans, frames = bundled(plan, inp, [2, 3, 4, 5], {2: {"flags": 1}})
    run = entry.run(message, spans, inp.attachment)
    assert run is not None and (run.seq, run.windows) == (2, 4)
    one_by_one = [decode(f) for f in frames]
    assert np.array_equal(run.data, np.concatenate([f.data for f in one_by_one]))
    for i, expected in enumerate(one_by_one):
        frame = run.frame(i, inp.rate)
        assert (frame.seq, frame.first, frame.rate, frame.flags) == \
            (expected.seq, expected.first, expected.rate, expected.flags)
        assert np.array_equal(frame.data, expected.data)
    assert said == []


@pytest.mark.parametrize("what, windows, change", [
    ("another producer", [0, 1, 2], {}),
    ("a gap before it", [1, 2, 3], {}),
    ("a gap inside it", [0, 1, 3], {}),
    ("a window twice", [0, 1, 1], {}),
    ("another width in one frame", [0, 1, 2], {1: {"data": np.zeros((4, 2))}}),
    ("another rate in one frame", [0, 1, 2], {2: {"rate": 123.0}}),
    ("samples of another window", [0, 1, 2], {1: {"first": 0}}),
    ("a shortened last frame", [0, 1, 2], {2: {"flags": FLAG_LAST, "rows": 3}}),
    ("a window past the run", [-3, -2, -1], {2: {"seq": 10_000}}),
])
def test_a_run_that_is_not_even_and_in_order_is_left_to_the_frame_by_frame_check(collected, what, windows, change):
    plan, inp, entry, rejections, said = collected
    windows = [w % len(plan.windows) for w in windows]
    inp.last_seq = windows[0] - 1 if what != "a gap before it" else -1
    message, spans, _ = bundled(plan, inp, windows, change)
    attachment = b"rf1 bundles intruder" if what == "another producer" else inp.attachment
    assert entry.run(message, spans, attachment) is None
    assert rejections.count == 0
