"""The conformance checks of signed sessions (docs/protocol.md, "Signed sessions"), run by
`scamp-conformance --key FILE PORT`: the handshake, then each way a frame must be refused
(a replay, a forged tag, a frame tagged for the other direction, an unsigned frame, a jump of
more than 1,023 frames), each refused without an answer and counted in STATUS rx_bad_frames,
and a stranger's HELLO_SIGNED in the middle of a session, which must not end it."""

from __future__ import annotations

from collections.abc import Callable

from protocol.framing import Direction, encode
from protocol.messages import Ack, Arm, HelloAckSigned, MsgType, Result, SetRate, Status
from protocol.signing import StationSide, signed_frame
from protocol.vehicle import DEFAULT_BAUD

from .checks import CheckResult, Suite, run_checks
from .link import ConformanceLink

STATUS_MS = 100  # the STATUS stream the checks read rx_bad_frames from


def check_handshake(s: Suite) -> None:
    link, signing = s.link, _signing(s)
    mark = len(link.inbox)
    link.send(signing.hello())
    r = link.wait_for(HelloAckSigned, s.wall(s.answer_ms + 1000), mark)
    if r is None:
        ack = next(
            (x.message for x in link.inbox[mark:]
             if isinstance(x.message, Ack) and x.message.type == MsgType.HELLO_SIGNED),
            None,
        )  # fmt: skip
        seen = (
            "a HELLO_ACK_SIGNED whose tag does not verify under this key"
            if signing.bad_hello_ack
            else f"ACK {ack.result.name}"
            if isinstance(ack, Ack)
            else "no answer"
        )
        s.add("signed.handshake", False, seen, "HELLO_ACK_SIGNED that verifies")
        return
    assert isinstance(r.message, HelloAckSigned)
    s.info = r.message.hello_ack
    link.time_scale = s.info.time_scale
    s.add("signed.handshake", True, f"HELLO_ACK_SIGNED from {s.info.firmware_id!r} verifies")
    s.expect_result("signed.set_rate", SetRate(MsgType.STATUS, STATUS_MS), Result.OK)
    s.expect_result("signed.arm", Arm(True), Result.OK)


def _refused(s: Suite, name: str, wire: bytes, what: str) -> None:
    """`wire` must get no answer, change nothing, and count once in rx_bad_frames."""
    before = s.next_status()
    mark = len(s.link.inbox)
    s.link.write(wire)
    s.link.poll(s.wall(s.answer_ms))
    answered = [r for r in s.link.inbox[mark:] if isinstance(r.message, Ack)]
    after = s.next_status()
    if before is None or after is None:
        s.add(name, False, "no signed STATUS to read rx_bad_frames from", what)
        return
    counted = (after.rx_bad_frames - before.rx_bad_frames) & 0xFFFF
    s.add(
        name,
        not answered and counted == 1,
        f"{len(answered)} answer(s), rx_bad_frames +{counted}",
        f"{what}: no answer, rx_bad_frames +1",
    )


def check_refusals(s: Suite) -> None:
    signing = _signing(s)
    assert signing.sender is not None and signing.session is not None
    seq = s.link.seq.take()
    arm = signing.sender.sign(seq, MsgType.ARM, b"\x01")
    s.link.write(arm)
    s.link.poll(s.wall(s.answer_ms))
    _refused(s, "signed.replay", arm, "the same signed frame again")
    seq = s.link.seq.take()
    forged = bytearray(signing.sender.sign(seq, MsgType.ARM, b"\x01"))
    forged[-3] ^= 0x01  # the tag's last byte, CRC made good again below
    body = bytes(forged[2:-2])
    _refused(s, "signed.forged_tag", encode(body[1], body[2], body[3:]), "a flipped tag bit")
    counter = signing.sender.counter_for(s.link.seq.take())
    reflected = signed_frame(
        signing.session, Direction.VEHICLE_TO_STATION, counter, MsgType.ARM, b"\x01"
    )
    _refused(s, "signed.reflected", reflected, "tagged for the other direction")
    unsigned = encode(s.link.seq.take(), MsgType.ARM, b"\x01")
    _refused(s, "signed.unsigned", unsigned, "an unsigned frame in the session")
    s.expect_result("signed.still_taken", Arm(True), Result.OK)


def check_stranger_hello(s: Suite) -> None:
    """A HELLO_SIGNED from someone else (fresh nonce, same key id): the vehicle may answer
    it, but the running session goes on, its frames still signed under the running key."""
    signing = _signing(s)
    stranger = StationSide(bytes(32), signing.key_id)
    s.link.write(stranger.hello().to_frame(s.link.seq.take()))
    s.link.poll(s.wall(s.answer_ms))
    status = s.next_status()
    s.add(
        "signed.stranger_hello.statuses_verify",
        isinstance(status, Status),
        "STATUS still verifies under the running key" if status else "no STATUS verifies",
        "the running session's STATUS",
    )
    s.expect_result("signed.stranger_hello.session_goes_on", Arm(True), Result.OK)


def check_long_loss(s: Suite) -> None:
    """1,100 frames the vehicle never saw: beyond the 4 candidate counters, refused; a new
    handshake then starts a session that is taken."""
    signing = _signing(s)
    assert signing.sender is not None and signing.session is not None
    seq = s.link.seq.take()
    counter = signing.sender.counter_for(seq) + 1100
    jumped = signed_frame(
        signing.session, Direction.STATION_TO_VEHICLE, counter, MsgType.ARM, b"\x01"
    )
    _refused(s, "signed.after_1100_lost", jumped, "1,100 frames on: beyond the candidates")
    check_handshake_again(s)


def check_handshake_again(s: Suite) -> None:
    link, signing = s.link, _signing(s)
    mark = len(link.inbox)
    link.send(signing.hello())
    r = link.wait_for(HelloAckSigned, s.wall(s.answer_ms + 1000), mark)
    s.add("signed.new_handshake", r is not None, "HELLO_ACK_SIGNED" if r else "none", "one")
    if r is not None:
        s.expect_result("signed.new_session", Arm(True), Result.OK)


def _signing(s: Suite) -> StationSide:
    assert s.link.signing is not None
    return s.link.signing


SIGNED_CHECKS: list[Callable[[Suite], None]] = [
    check_handshake,
    check_refusals,
    check_stranger_hello,
    check_long_loss,
]


def run_signed_suite(
    port: str,
    key: bytes,
    key_id: int = 1,
    baud: int = DEFAULT_BAUD,
    report: Callable[[CheckResult], None] | None = None,
) -> list[CheckResult]:
    """The signed checks against the vehicle on `port`, holding `key` as `key_id`."""
    link = ConformanceLink(port, baud, StationSide(key, key_id))

    def in_session(s: Suite) -> bool:  # an unsigned ARM would be refused, and counted
        return s.info is not None and link.signing is not None and link.signing.in_session

    return run_checks(link, SIGNED_CHECKS, report, in_session)
