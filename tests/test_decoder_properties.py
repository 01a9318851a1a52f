"""Properties of the stream receiver under garbage and corruption."""

from hypothesis import given
from hypothesis import strategies as st

from protocol import MAX_FRAME, Decoder, crc16, encode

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
