"""Finding the LSL stream an lsl_in block asks for, and checking it against the block, with
errors that say what was looked for and what was seen (before the run starts)."""
from __future__ import annotations

import math

from pipeline.errors import UserError

#: LSL channel formats a signal can carry, by liblsl's code (1 float32 … 7 int64; 3 is string)
NUMERIC_FORMATS = {1: "float32", 2: "double64", 4: "int32", 5: "int16", 6: "int8", 7: "int64"}
#: how long to listen for the streams that are there, when the one asked for was not found
SURVEY_S = 1.0


def predicate(name: str, stream_type: str, source_id: str) -> str:
    """The XPath 1.0 query liblsl matches against each stream's description."""
    terms = [f"{key}='{value}'" for key, value in
             (("name", name), ("type", stream_type), ("source_id", source_id)) if value]
    return " and ".join(terms)


def looked_for(name: str, stream_type: str, source_id: str) -> str:
    """The query in words ("name 'EMG' and type 'EMG'")."""
    terms = [f"{key} {value!r}" for key, value in
             (("name", name), ("type", stream_type), ("source_id", source_id)) if value]
    return " and ".join(terms)


def describe(info) -> str:
    """One stream in words, for errors and status."""
    fmt = NUMERIC_FORMATS.get(info.channel_format(), "string")
    rate = info.nominal_srate()
    rate_text = f"{rate:g} Hz" if rate > 0 else "irregular rate"
    source = f", source_id {info.source_id()!r}" if info.source_id() else ""
    return (f"{info.name()!r} (type {info.type()!r}, {info.channel_count()} ch {fmt} at {rate_text}"
            f"{source}, host {info.hostname()})")


def find_stream(pylsl, *, name: str, stream_type: str, source_id: str, timeout: float,
                block: str, where: str):
    """The one stream matching the query, or a UserError listing what was seen instead."""
    query = looked_for(name, stream_type, source_id)
    found = pylsl.resolve_bypred(predicate(name, stream_type, source_id), minimum=1, timeout=timeout)
    if len(found) == 1:
        return found[0]
    if len(found) > 1:
        raise UserError(f"block '{block}': {len(found)} LSL streams match {query}: "
                        + "; ".join(describe(s) for s in found), block=block,
                        allowed="a query that one stream matches",
                        hint="add source_id (or a more specific name or stream_type)")
    seen = pylsl.resolve_streams(wait_time=min(SURVEY_S, timeout))
    listing = "; ".join(describe(s) for s in seen) if seen else "none"
    raise UserError(f"block '{block}': no LSL stream with {query} appeared within {timeout:g} s "
                    f"(streams seen: {listing})", block=block,
                    allowed=f"a stream with {query}, running in the same LSL session",
                    notes=[f"LSL here uses {where}"],
                    hint="is the stream's program running and streaming? resolve_timeout gives "
                         "it longer to appear")


def check_stream(info, *, rate: float, channels: int, block: str) -> None:
    """The stream's nominal rate and channel count must be the block's; its format numeric."""
    shown = describe(info)
    if info.channel_format() not in NUMERIC_FORMATS:
        raise UserError(f"block '{block}': LSL stream {shown} carries strings (markers), not samples",
                        block=block, allowed="a numeric stream (float32, double64, int8 … int64)")
    nominal = info.nominal_srate()
    if not math.isclose(nominal, rate, rel_tol=1e-9):
        got = f"{nominal:g} Hz" if nominal > 0 else "an irregular rate"
        raise UserError(f"block '{block}': LSL stream {shown} runs at {got}, the block at {rate:g} Hz",
                        block=block, allowed=f"a stream at {rate:g} Hz, or the block at the stream's "
                        "rate (rate: on the block, or the graph's rate)")
    if info.channel_count() != channels:
        raise UserError(f"block '{block}': LSL stream {shown} has {info.channel_count()} channels, "
                        f"the block declares channels: {channels}", block=block,
                        allowed=f"channels: {info.channel_count()}")


def channel_indices(select: list, labels: list, channels: int, block: str, shown: str) -> list[int]:
    """Zero-based channel indices for the block's `select` (one-based indices, or labels
    looked up in the stream's description); all channels when `select` is empty."""
    if not select:
        return list(range(channels))
    if isinstance(select[0], int):
        return [i - 1 for i in select]
    known = [label for label in labels if label]
    indices = []
    for label in select:
        if label not in labels:
            raise UserError(f"block '{block}': LSL stream {shown} has no channel labelled {label!r}",
                            block=block, allowed=", ".join(repr(x) for x in known) if known else
                            "none: the stream's description has no channel labels (select by index)")
        indices.append(labels.index(label))
    return indices
