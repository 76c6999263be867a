"""Writers of EMG recording files for the tests, independent of the readers under test.

EDF/BDF files are written with edfio's own writer in the tests. Here:

- `write_xdf`: a minimal XDF 1.0 file, by the specification (pyxdf only reads). The file is the
  magic "XDF:" and chunks, each [NumLengthBytes: 1, 4 or 8][Length: that many bytes, little
  endian, counting Tag and Content][Tag: uint16][Content]. Tags: 1 FileHeader (XML), 2
  StreamHeader (uint32 stream id, XML <info>), 3 Samples (stream id, a variable-length sample
  count, then per sample [TimeStampBytes: 0 or 8][TimeStamp: double][values, little endian]),
  6 StreamFooter (stream id, XML with first/last time stamp and sample_count). A
  variable-length integer is [NumBytes: 1, 4 or 8][value in that many bytes].
- `write_opensignals`: an OpenSignals (PLUX) .h5 in the layout of the real
  ../shared/data/bsnb_emg_bursts.h5: a group per device named by its MAC address, with the
  attributes `sampling rate`, `resolution`, `channels`, `nsamples`, `device`, and datasets
  raw/channel_N (samples × 1, uint16 ADC counts, attributes `label` and `sensor`), raw/nSeq,
  digital/digital_1.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from xml.sax.saxutils import escape

import numpy as np

XDF_FORMATS = {"float32": "<f4", "double64": "<f8", "int16": "<i2", "int32": "<i4", "int8": "<i1",
               "int64": "<i8"}


@dataclass
class XdfStream:
    """One stream to write: its header fields, channel metadata and samples (samples × channels)."""

    name: str
    kind: str
    rate: float
    values: object                      # an array (numeric formats) or a list of [text] (string)
    channel_format: str = "float32"
    channels: list = field(default_factory=list)   # (label, unit or None) per channel; [] for none
    footer: bool = True
    footer_count: int | None = None     # the footer's sample_count (default: the samples written)
    chunk: int = 97                     # samples per Samples chunk


def write_xdf(path, streams: list[XdfStream]) -> None:
    out = bytearray(b"XDF:")
    out += _chunk(1, b'<?xml version="1.0"?><info><version>1.0</version></info>')
    for sid, stream in enumerate(streams, start=1):
        out += _chunk(2, struct.pack("<I", sid) + _stream_header(stream))
    for sid, stream in enumerate(streams, start=1):
        n = len(stream.values)
        for first in range(0, n, stream.chunk):
            out += _chunk(3, struct.pack("<I", sid) + _samples(stream, first, min(n, first + stream.chunk)))
    for sid, stream in enumerate(streams, start=1):
        if stream.footer:
            n = len(stream.values)
            footer = (f"<?xml version=\"1.0\"?><info><first_timestamp>0</first_timestamp><last_timestamp>"
                      f"{(n - 1) / stream.rate if stream.rate else 0}</last_timestamp>"
                      f"<sample_count>{n if stream.footer_count is None else stream.footer_count}"
                      "</sample_count></info>")
            out += _chunk(6, struct.pack("<I", sid) + footer.encode())
    with open(path, "wb") as f:
        f.write(bytes(out))


def _stream_header(stream: XdfStream) -> bytes:
    width = 1 if stream.channel_format == "string" else np.asarray(stream.values).shape[1]
    channels = "".join(
        "<channel>" + f"<label>{escape(label)}</label>" + (f"<unit>{escape(unit)}</unit>" if unit else "")
        + "<type>EMG</type></channel>" for label, unit in stream.channels)
    desc = f"<desc><channels>{channels}</channels></desc>" if stream.channels else "<desc></desc>"
    xml = (f"<?xml version=\"1.0\"?><info><name>{escape(stream.name)}</name><type>{escape(stream.kind)}</type>"
           f"<channel_count>{width}</channel_count><nominal_srate>{stream.rate:g}</nominal_srate>"
           f"<channel_format>{stream.channel_format}</channel_format><source_id>test</source_id>"
           f"<created_at>0</created_at>{desc}</info>")
    return xml.encode()


def _samples(stream: XdfStream, first: int, end: int) -> bytes:
    out = bytearray(_varlen(end - first))
    for k in range(first, end):
        if k % 3 == 0 or not stream.rate:     # a time stamp on some samples; the others deduced
            out += b"\x08" + struct.pack("<d", k / stream.rate if stream.rate else float(k))
        else:
            out += b"\x00"
        if stream.channel_format == "string":
            for text in stream.values[k]:
                data = text.encode()
                out += _varlen(len(data)) + data
        else:
            out += np.asarray(stream.values[k], dtype=XDF_FORMATS[stream.channel_format]).tobytes()
    return bytes(out)


def _varlen(n: int) -> bytes:
    if n < 256:
        return b"\x01" + struct.pack("<B", n)
    if n < 2 ** 32:
        return b"\x04" + struct.pack("<I", n)
    return b"\x08" + struct.pack("<Q", n)


def _chunk(tag: int, content: bytes) -> bytes:
    return _varlen(2 + len(content)) + struct.pack("<H", tag) + content


@dataclass
class PluxChannel:
    """A raw/channel_N dataset: ADC counts, its label and sensor."""

    number: int
    raw: np.ndarray
    label: str
    sensor: str = "EMG"


def write_opensignals(path, devices: dict, rate: int = 1000, bits: int = 16, device: str = "channeller",
                      nsamples: int | None = None) -> None:
    """devices: MAC address → [PluxChannel, …] (all of one length)."""
    import h5py     # an optional extra; the tests that call this need it anyway
    with h5py.File(path, "w") as f:
        for mac, channels in devices.items():
            n = len(channels[0].raw)
            group = f.create_group(mac)
            group.attrs["sampling rate"] = np.int32(rate)
            group.attrs["resolution"] = np.array([bits] * len(channels), dtype=np.int32)
            group.attrs["channels"] = np.array([c.number for c in channels], dtype=np.int32)
            group.attrs["nsamples"] = np.int32(n if nsamples is None else nsamples)
            group.attrs["device"] = device
            group.attrs["device name"] = mac
            raw = group.create_group("raw")
            for c in channels:
                data = raw.create_dataset(f"channel_{c.number}", data=np.asarray(c.raw, dtype=np.uint16)[:, None])
                data.attrs["label"] = c.label
                data.attrs["sensor"] = c.sensor
            raw.create_dataset("nSeq", data=(np.arange(n) % 16).astype(np.uint16)[:, None])
            group.create_group("digital").create_dataset("digital_1", data=np.zeros((n, 1), dtype=np.uint16))
