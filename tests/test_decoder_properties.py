"""Properties of the stream receiver under garbage and corruption."""

from hypothesis import given
from hypothesis import strategies as st

import protocol as p
from protocol import (
    MAX_FRAME,
    MESSAGE_CLASSES,
    Decoder,
    MessageDecoder,
    ProtocolError,
    Undecodable,
    crc16,
    decode,
    encode,
)

frames_st = st.lists(
    st.tuples(st.integers(0, 255), st.integers(0, 255), st.binary(max_size=48)), max_size=20
)


def _feed_in_chunks(decoder: Decoder, data: bytes, cuts: list[int]) -> list:
    out, last = [], 0
    for cut in [*sorted({c % (len(data) + 1) for c in cuts}), len(data)]:
        out += decoder.feed(data[last:cut])
        last = cut
    return out


@given(st.binary(max_size=2000), st.lists(st.integers(0, 4000), max_size=10))
def test_garbage_never_raises_and_every_delivered_frame_has_a_good_crc(data, cuts) -> None:
    decoder = Decoder()
    for frame in _feed_in_chunks(decoder, data, cuts):
        wire = frame.to_bytes()
        assert crc16(wire[2:-2]) == int.from_bytes(wire[-2:], "big")
        assert wire in data
    assert decoder.dropped + decoder.buffered + sum(
        7 + len(f.payload) for f in Decoder().feed(data)
    ) == len(data)


@given(frames_st, st.lists(st.integers(0, 100000), max_size=10))
def test_chunking_does_not_change_the_result(specs, cuts) -> None:
    data = b"".join(encode(*s) for s in specs)
    whole = Decoder()
    chunked = Decoder()
    assert whole.feed(data) == _feed_in_chunks(chunked, data, cuts)
    assert (whole.dropped, whole.crc_errors, whole.lost) == (
        chunked.dropped,
        chunked.crc_errors,
        chunked.lost,
    )


corruption_st = st.lists(
    st.tuples(
        st.sampled_from(["flip", "insert", "delete"]),
        st.integers(0, 10**6),
        st.binary(min_size=1, max_size=12),
    ),
    max_size=8,
)


@given(frames_st, corruption_st)
def test_corruption_loses_only_the_frames_it_touches(specs, corruptions) -> None:
    # Build the stream, tracking which byte of it came from which frame.
    data = bytearray()
    owner: list[int | None] = []  # frame index of each byte, None for inserted garbage
    for i, s in enumerate(specs):
        wire = encode(*s)
        data += wire
        owner += [i] * len(wire)
    touched: set[int] = set()
    for kind, where, junk in corruptions:
        at = where % (len(data) + 1)
        if kind == "insert":
            data[at:at] = junk
            owner[at:at] = [None] * len(junk)
            # garbage between two bytes of a frame splits it
            if (
                0 < at < len(owner) - len(junk)
                and owner[at - 1] is not None
                and (owner[at - 1] == owner[at + len(junk)])
            ):
                touched.add(owner[at - 1])
        elif at < len(data):
            if kind == "delete":
                end = min(len(data), at + len(junk))
                touched.update(o for o in owner[at:end] if o is not None)
                if at > 0 and owner[at - 1] is not None:
                    touched.add(owner[at - 1])
                del data[at:end]
                del owner[at:end]
            else:
                end = min(len(data), at + len(junk))
                for j in range(at, end):
                    data[j] ^= junk[j - at] or 0xFF  # always a different byte
                touched.update(o for o in owner[at:end] if o is not None)
    decoder = Decoder()
    # an idle line afterwards: a false start near the end must not hold a frame back forever
    delivered = decoder.feed(bytes(data) + bytes(MAX_FRAME))
    got = [(f.seq, f.type, f.payload) for f in delivered]
    for frame in delivered:
        assert crc16(frame.to_bytes()[2:-2]) == int.from_bytes(frame.to_bytes()[-2:], "big")
    intact = [tuple(s) for i, s in enumerate(specs) if i not in touched]
    it = iter(got)
    for spec in intact:  # every intact frame arrives, in order
        assert any(spec == g for g in it), f"intact frame {spec} was lost"


# frames of the spec's own types (payloads of the right size half the time, random bytes in
# them, so bad enum codes too) mixed with any other TYPE, with garbage between them
typed_frames_st = st.lists(
    st.one_of(
        st.sampled_from(sorted(MESSAGE_CLASSES)).flatmap(
            lambda t: st.tuples(
                st.integers(0, 255),
                st.just(t),
                st.binary(
                    min_size=MESSAGE_CLASSES[t].STRUCT.size, max_size=MESSAGE_CLASSES[t].STRUCT.size
                ),
            )
        ),
        st.tuples(st.integers(0, 255), st.integers(0, 255), st.binary(max_size=48)),
        st.tuples(st.none(), st.none(), st.binary(max_size=8)),  # garbage
    ),
    max_size=30,
)


@given(typed_frames_st, st.lists(st.integers(0, 4000), max_size=6))
def test_message_decoder_agrees_with_decoder_then_decode(parts, cuts) -> None:
    wire = b"".join(junk if seq is None else encode(seq, type_, junk) for seq, type_, junk in parts)
    expected = []
    for frame in _feed_in_chunks(Decoder(), wire, []):
        try:
            expected.append(decode(frame))
        except ProtocolError as err:
            expected.append((frame, type(err), str(err)))
    stream = MessageDecoder()
    got = []
    for event in _feed_in_chunks(stream, wire, cuts):
        if isinstance(event, Undecodable):
            got.append((event.frame, type(event.error), str(event.error)))
        else:
            got.append(event)
    assert got == expected
    reference = Decoder()
    reference.feed(wire)
    assert stream.counters == reference.counters


@given(frames_st, st.binary(max_size=200), st.lists(st.integers(0, 4000), max_size=6))
def test_raw_frames_are_each_good_frames_own_bytes(specs, junk, cuts) -> None:
    """feed_raw gives, for each frame feed would, its bytes as they came, however the
    stream is cut and whatever garbage comes before it."""
    data = junk + b"".join(encode(*s) for s in specs)
    frames = Decoder().feed(data)
    raw, last = [], 0
    decoder = Decoder()
    for cut in [*sorted({c % (len(data) + 1) for c in cuts}), len(data)]:
        raw += decoder.feed_raw(data[last:cut])
        last = cut
    assert raw == [f.to_bytes() for f in frames]


def test_a_frame_its_sender_never_finished_is_forgotten_not_a_crc_error() -> None:
    """A vehicle that restarts mid-frame (engaging lockstep) never sends the rest: with the
    start forgotten, its next frame is read whole, not as that rest and a CRC error."""
    decoder = p.Decoder()
    cut = p.Status().to_frame(7)[:10]
    assert decoder.feed(cut) == [] and decoder.buffered == 10
    decoder.forget_partial()
    frames = decoder.feed(p.Hello().to_frame(0))
    assert len(frames) == 1 and decoder.crc_errors == 0 and decoder.dropped == 0
