"""The vehicle's side of lockstep, with no pty: engaging restarts it at time 0, a grant runs
the firmware loop to the time granted or to the moment a frame it sends is whole at the
station, and a grant it cannot honour is answered with why."""

import protocol as p
from firmware_sim import Emulator, EmulatorConfig
from firmware_sim.lockstep import Lockstep

CONFIG = EmulatorConfig(lockstep=True)


def _frame(message: p.Message) -> p.Frame:
    (frame,) = p.Decoder().feed(message.to_frame(0))
    return frame


class _Station:
    """Grants time the way the station's loop does, and reads what comes back."""

    def __init__(self) -> None:
        self.boots = 0
        self.lockstep = Lockstep(self._boot)
        self.emu = Emulator(CONFIG)
        self.decoder = p.MessageDecoder()

    def _boot(self) -> Emulator:
        self.boots += 1
        return Emulator(CONFIG)

    def ask(self, message: p.Message) -> tuple[list[p.Message], p.SimClock]:
        self.emu, out = self.lockstep.handle(_frame(message), self.emu)
        *in_band, clock = self.decoder.feed(out)
        assert isinstance(clock, p.SimClock)
        return in_band, clock  # type: ignore[return-value]

    def run_to(self, until_us: int) -> list[p.Message]:
        """Grant after grant until the clock stands at until_us; what came meanwhile."""
        frames: list[p.Message] = []
        while self.lockstep.now_us < until_us:
            got, clock = self.ask(p.SimStep(until_us))
            assert clock.result is p.Result.OK
            frames += got
        return frames

    def send(self, message: p.Message, seq: int) -> None:
        self.emu.receive(message.to_frame(seq), at=self.lockstep.now_s)


def test_the_vehicle_offers_lockstep_in_hello_ack() -> None:
    assert CONFIG.hello_ack().lockstep
    assert not EmulatorConfig().hello_ack().lockstep


def test_engaging_restarts_the_vehicle_at_time_zero() -> None:
    station = _Station()
    station.emu.run_until(3.0)
    _, clock = station.ask(p.SimLockstep(True))
    assert clock == p.SimClock(0, p.Result.OK)
    assert station.boots == 1 and station.emu.time_s == 0.0


def test_a_grant_stops_when_a_frame_is_whole_at_the_station() -> None:
    station = _Station()
    station.ask(p.SimLockstep(True))
    station.send(p.Hello(), seq=0)
    frames, clock = station.ask(p.SimStep(5_000_000))
    # HELLO is 8 bytes on the line (8.3 ms), read at the tick of 20 ms; HELLO_ACK is 27 bytes
    assert frames == [CONFIG.hello_ack()]
    assert clock.time_us == 20_000 + 28_125  # 27 bytes at 960 bytes/s, to the microsecond
    # STATUS every 100 ms: the next grant stops at the first one's last byte
    frames, clock = station.ask(p.SimStep(5_000_000))
    assert isinstance(frames[0], p.Status) and frames[0].time_ms == 100
    assert clock.time_us == 100_000 + 26_042


def test_with_nothing_to_send_a_grant_runs_to_its_end() -> None:
    station = _Station()
    station.ask(p.SimLockstep(True))
    station.send(p.SetRate(p.MsgType.STATUS, 0), seq=0)
    frames, clock = station.ask(p.SimStep(10_000))  # nothing whole yet
    assert clock.time_us == 10_000 and frames == []
    frames, clock = station.ask(p.SimStep(2_000_000))  # read at 20 ms, 10 bytes back
    assert [type(f) for f in frames] == [p.Ack] and clock.time_us == 20_000 + 10_417
    frames, clock = station.ask(p.SimStep(2_000_000))  # STATUS is off: nothing more
    assert frames == [] and clock.time_us == 2_000_000
    assert station.emu.time_s == 2.0  # the tick at 2.0 s itself has not run


def test_a_grant_to_the_past_or_while_not_engaged_is_refused_with_why() -> None:
    station = _Station()
    _, clock = station.ask(p.SimStep(1_000))
    assert clock.result is p.Result.DENIED
    station.ask(p.SimLockstep(True))
    station.run_to(500_000)
    _, clock = station.ask(p.SimStep(400_000))
    assert clock == p.SimClock(500_000, p.Result.BAD_VALUE)
    assert station.lockstep.stats.refused == 2


def test_leaving_lockstep_says_where_the_clock_stands() -> None:
    station = _Station()
    station.ask(p.SimLockstep(True))
    station.run_to(300_000)
    _, clock = station.ask(p.SimLockstep(False))
    assert not station.lockstep.engaged
    assert station.lockstep.stats.left == ["the station left lockstep"]
    assert clock.time_us == 300_000


def test_lockstep_frames_sent_in_band_are_denied() -> None:
    emu = Emulator(CONFIG)
    emu.receive(p.SimStep(10).to_frame(0))
    emu.run_until(0.1)
    acks = [m for m in p.MessageDecoder().feed(emu.take_output()) if isinstance(m, p.Ack)]
    assert acks == [p.Ack(0, p.MsgType.SIM_STEP, p.Result.DENIED)]
    assert emu.referee.counts["lockstep_not_offered"] == 1
