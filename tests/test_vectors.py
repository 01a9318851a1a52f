"""Every vector in SPEC.md's vectors.jsonl, fed whole and one byte at a time."""

import json
from pathlib import Path

import pytest

import protocol as p
from protocol import Decoder, crc16, encode

VECTORS = [
    json.loads(line)
    for line in (Path(__file__).parent / "vectors.jsonl").read_text().splitlines()
    if line.strip()
]


def _run(decoder: Decoder, wire: bytes, whole: bool) -> list[tuple[int, int, str]]:
    chunks = [wire] if whole else [wire[i : i + 1] for i in range(len(wire))]
    return [(f.seq, f.type, f.payload.hex()) for c in chunks for f in decoder.feed(c)]


@pytest.mark.parametrize("whole", [True, False], ids=["whole", "bytewise"])
@pytest.mark.parametrize("vector", VECTORS, ids=[v["name"] for v in VECTORS])
def test_vector(vector: dict, whole: bool) -> None:
    decoder = Decoder()
    got = _run(decoder, bytes.fromhex(vector["wire"]), whole)
    assert got == [(f["seq"], f["type"], f["payload"]) for f in vector["frames"]]
    assert decoder.dropped == vector["dropped"]
    assert decoder.crc_errors == vector["crc_errors"]


def test_crc_check_value() -> None:
    assert crc16(b"123456789") == 0x29B1


@pytest.mark.parametrize(
    "vector",
    [v for v in VECTORS if len(v["frames"]) == 1 and v["dropped"] == 0],
    ids=lambda v: v["name"],
)
def test_encode_reproduces_clean_vectors(vector: dict) -> None:
    frame = vector["frames"][0]
    assert (
        encode(frame["seq"], frame["type"], bytes.fromhex(frame["payload"])).hex()
        == (vector["wire"])
    )


def test_seq_gap_counts_lost_frames_per_direction() -> None:
    decoder = Decoder()
    wire = encode(250, 0x11) + encode(253, 0x11) + encode(2, 0x11)  # 2 lost, then 4 across the wrap
    wire += encode(7, 0x82, bytes(18)) + encode(8, 0x82, bytes(18))  # the other direction: none
    decoder.feed(wire)
    assert decoder.lost == 6
    by_dir = {d.value: n for d, n in decoder.lost_by_direction.items()}
    assert by_dir == {"station->vehicle": 6, "vehicle->station": 0}


@pytest.mark.parametrize("whole", [True, False], ids=["whole", "bytewise"])
@pytest.mark.parametrize("vector", VECTORS, ids=[v["name"] for v in VECTORS])
def test_message_decoder_agrees_with_decoder_and_decode(vector: dict, whole: bool) -> None:
    wire = bytes.fromhex(vector["wire"])
    chunks = [wire] if whole else [wire[i : i + 1] for i in range(len(wire))]
    stream = p.MessageDecoder()
    got = [m for c in chunks for m in stream.feed(c)]
    frames = [p.Frame(f["seq"], f["type"], bytes.fromhex(f["payload"])) for f in vector["frames"]]
    assert len(got) == len(frames)
    for event, frame in zip(got, frames, strict=True):
        if isinstance(event, p.Undecodable):
            assert event.frame == frame
            with pytest.raises(type(event.error)):
                p.decode(frame)
        else:
            assert event == p.decode(frame)
    assert (stream.counters.dropped, stream.counters.crc_errors) == (
        vector["dropped"],
        vector["crc_errors"],
    )
