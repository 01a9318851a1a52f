"""Codec throughput: our Decoder + decode() against pymavlink's parse_buffer, in the same run.

Prints frames/s and MB/s for decoding and encoding a stream of MOTOR_CMD and STATUS frames,
clean and with 1% of bytes corrupted, then pymavlink on MAVLink v2 frames of similar size,
and the ratio of bytes-to-typed-messages rates (ours / pymavlink). Goal: at least 3x.

    python3 benchmarks/bench_codec.py [--frames N]
"""

from __future__ import annotations

import argparse
import random
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import protocol as p
from benchmarks.machine import describe
from protocol.crc import crc_is_native


def our_messages(n: int) -> list[p.Message]:
    rng = random.Random(1)
    out: list[p.Message] = []
    for i in range(n):
        if i % 2:
            out.append(p.MotorCmd(tuple(rng.randint(-128, 127) for _ in range(6))))
        else:
            out.append(
                p.Status(
                    time_ms=i * 20,
                    mode=p.Mode.ARMED,
                    last_cmd_seq=i & 0xFF,
                    prop_speeds=tuple(rng.randint(-128, 127) for _ in range(6)),
                )
            )
    return out


def corrupt(data: bytes, fraction: float, seed: int = 2) -> bytes:
    rng = random.Random(seed)
    out = bytearray(data)
    for _ in range(int(len(out) * fraction)):
        out[rng.randrange(len(out))] = rng.randrange(256)
    return bytes(out)


def best_of(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def decode_stream(data: bytes, chunk: int = 4096) -> int:
    decoder = p.Decoder()
    n = 0
    decode = p.decode
    for i in range(0, len(data), chunk):
        for frame in decoder.feed(data[i : i + chunk]):
            try:
                decode(frame)
                n += 1
            except p.ProtocolError:
                pass
    return n


def decode_messages(data: bytes, chunk: int = 4096) -> int:
    """The same in one pass: MessageDecoder (bytes in, typed messages out, like parse_buffer)."""
    decoder = p.MessageDecoder()
    n = 0
    for i in range(0, len(data), chunk):
        for msg in decoder.feed(data[i : i + chunk]):
            n += not isinstance(msg, p.Undecodable)
    return n


def mavlink_stream(n: int) -> tuple[bytes, object]:
    from pymavlink.dialects.v20 import common as mavlink

    class Sink:
        def write(self, _: bytes) -> None:
            pass

    mav = mavlink.MAVLink(Sink(), srcSystem=1, srcComponent=1)
    rng = random.Random(3)
    parts = []
    for i in range(n):
        # the two smallest common messages, as near our 13- and 25-byte frames as MAVLink gets
        if i % 2:
            msg = mav.heartbeat_encode(2, 3, 0, 0, 4)  # 21-byte frame
        else:
            msg = mav.system_time_encode(rng.getrandbits(63), rng.getrandbits(31))  # 24 bytes
        parts.append(msg.pack(mav))
    return b"".join(parts), mavlink


def mavlink_parse(data: bytes, mavlink, chunk: int = 4096) -> int:
    class Sink:
        def write(self, _: bytes) -> None:
            pass

    mav = mavlink.MAVLink(Sink())
    mav.robust_parsing = True
    n = 0
    for i in range(0, len(data), chunk):
        msgs = mav.parse_buffer(data[i : i + chunk])
        if msgs:
            n += len(msgs)
    return n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200_000)
    args = ap.parse_args()
    n = args.frames
    print(f"machine: {describe()}")
    print(f"crcmod C extension: {crc_is_native()}")
    msgs = our_messages(n)
    # SEQ counts per sender (SPEC): MOTOR_CMD and STATUS come from the two ends of the link,
    # so each keeps its own counter and the clean stream loses nothing
    counters = {d: p.SeqCounter() for d in p.Direction}
    senders = [counters[p.Direction.of_type(m.TYPE)] for m in msgs]

    def encode_all() -> bytes:
        return b"".join(m.to_frame(sender.take()) for m, sender in zip(msgs, senders, strict=True))

    t_enc = best_of(encode_all)
    clean = encode_all()
    print(
        f"encode: {n / t_enc:12,.0f} frames/s {len(clean) / t_enc / 1e6:7.2f} MB/s "
        f"(mean frame {len(clean) / n:.1f} bytes)"
    )
    check = p.Decoder()
    check.feed(clean)
    assert check.lost == 0, "the clean stream should lose nothing"
    for label, data in (("clean", clean), ("1% corrupted", corrupt(clean, 0.01))):
        for how, fn in (("Decoder+decode", decode_stream), ("MessageDecoder", decode_messages)):
            got = fn(data)
            t = best_of(lambda d=data, f=fn: f(d))
            print(
                f"decode {label:>12} {how:>14}: {got / t:10,.0f} frames/s "
                f"{len(data) / t / 1e6:6.2f} MB/s ({got} typed messages)"
            )
    try:
        mav_data, mavlink = mavlink_stream(n)
    except ImportError:
        print("pymavlink not installed (pip install '.[bench]'): no ratio")
        return
    got = mavlink_parse(mav_data, mavlink)
    t = best_of(lambda: mavlink_parse(mav_data, mavlink))
    mav_rate = len(mav_data) / t
    print(
        f"pymavlink parse_buffer     : {got / t:12,.0f} frames/s {mav_rate / 1e6:7.2f} MB/s "
        f"(mean frame {len(mav_data) / n:.1f} bytes, {got} typed messages)"
    )
    # The machine's speed drifts between runs: measure the ratio in alternating rounds,
    # each side timed right after the other, and report the median and the range.
    ratios = []
    for _ in range(5):
        ours = len(clean) / best_of(lambda: decode_messages(clean), repeat=1)
        theirs = len(mav_data) / best_of(lambda: mavlink_parse(mav_data, mavlink), repeat=1)
        ratios.append(ours / theirs)
    ratios.sort()
    ratio = ratios[len(ratios) // 2]
    print(
        "ratio MessageDecoder/pymavlink (bytes to typed messages, clean), 5 alternating "
        "rounds: "
        f"median {ratio:.1f}x, range {ratios[0]:.1f}x..{ratios[-1]:.1f}x "
        f"(goal >= 3x: {'met' if ratio >= 3 else 'NOT met'})"
    )


if __name__ == "__main__":
    main()
