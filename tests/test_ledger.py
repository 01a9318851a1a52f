"""The stream's ledger: which command the vehicle should be applying at each tick, checked
against STATUS (last_cmd_seq at the tick it was stamped), and what the vehicle applied
beyond that."""

from station.runtime.ledger import CommandLedger, lag_between

TICK = 0.02


def _ledger(commands: list[int]) -> CommandLedger:
    """Frame k (SEQ 100 + k) meant for tick k, every prop at commands[k]."""
    ledger = CommandLedger(TICK)
    for k, c in enumerate(commands):
        ledger.record(k * TICK - 0.003, 100 + k, (c,) * 6)  # whole 3 ms before tick k
    return ledger


def test_a_vehicle_on_the_stream_owes_nothing() -> None:
    ledger = _ledger([10 * k for k in range(20)])
    for tick in (2, 5, 7, 10):
        assert ledger.reconcile(tick * 20, 100 + tick) == [0] * 6
    assert ledger.mismatches == 0


def test_a_vehicle_a_frame_behind_applied_the_one_before_at_each_tick() -> None:
    ledger = _ledger([10 * k for k in range(20)])
    assert ledger.reconcile(40, 102) == [0] * 6
    # at tick 5 it was on frame 4: one behind, since as late as can be (tick 5 alone)
    assert ledger.reconcile(100, 104) == [-10] * 6
    # back on the stream at tick 10: caught up as early as can be (nothing more owed)
    assert ledger.reconcile(200, 110) == [0] * 6
    assert ledger.mismatches == 1


def test_a_held_command_the_stream_did_not_know_of_is_what_it_held() -> None:
    # the vehicle sat on frame 3 (30) through ticks 4..8, meant for 0 (a stop)
    commands = [30] * 4 + [0] * 10
    ledger = _ledger(commands)
    assert ledger.reconcile(60, 103) == [0] * 6
    extra = [0] * 6
    for tick in (5, 7):
        extra = [a + b for a, b in zip(extra, ledger.reconcile(tick * 20, 103), strict=True)]
    assert extra == [30 * 4] * 6  # ticks 4..7, each 30 beyond the belief


def test_two_frames_for_one_tick_leave_only_the_last_believed() -> None:
    ledger = CommandLedger(TICK)
    ledger.record(0.017, 1, (5,) * 6)
    ledger.record(0.019, 2, (7,) * 6)  # both whole before tick 1: the vehicle takes 7
    assert ledger.reconcile(20, 2) == [0] * 6


def test_a_status_about_frames_it_never_recorded_changes_nothing() -> None:
    ledger = _ledger([1, 2, 3])
    assert ledger.reconcile(40, 7) == [0] * 6  # a SEQ it did not send in this flight
    ledger.reset()
    assert ledger.reconcile(40, 102) == [0] * 6  # a new source owes nothing of the old


def test_the_lag_between_two_status_is_as_small_as_they_allow() -> None:
    # growing from 0 to 3 over 5 ticks: held for the last 3 (it grows one a tick at most)
    assert [lag_between(0, 3, left) for left in (4, 3, 2, 1, 0)] == [0, 0, 1, 2, 3]
    # shrinking: at once
    assert [lag_between(4, 1, left) for left in (3, 0)] == [1, 1]
    # ahead of the stream, the same either way round
    assert [lag_between(0, -2, left) for left in (2, 1, 0)] == [0, -1, -2]
    assert lag_between(2, -1, 3) == 0 and lag_between(-1, 0, 1) == 0


def test_a_seq_from_256_frames_ago_is_not_taken_for_the_one_meant() -> None:
    ledger = CommandLedger(TICK)
    for k in range(280):  # SEQ wraps: frame k has SEQ k % 256
        ledger.record(k * TICK - 0.003, k % 256, (k % 7,) * 6)
    ledger.record(280 * TICK - 0.009, 24, (9,) * 6)
    ledger.record(280 * TICK - 0.003, 25, (1,) * 6)  # for the same tick: SEQ 24 is not kept
    # the vehicle says SEQ 24 at tick 280: not frame 24, 256 frames before
    assert ledger.reconcile(280 * 20, 24) == [0] * 6
