"""What Level 2 switches to: the session's authority, less what a failed prop's pair no
longer pushes."""

import pytest

from station.session.control.authority_left import authority_left


@pytest.mark.parametrize(
    ("authority", "prop_ok", "left"),
    [
        ("a", 0b111111, "{A1, A2, A3, A4}"),  # Example (a), all healthy
        ("a", 0b001111, "{A1, A2, A4}"),  # the yaw pair dead: Example (b)
        ("a", 0b011111, "{A1, A2, A4}"),  # one of the pair is enough to lose yaw
        ("full", 0b111110, "{A2, A3, A4, A5}"),  # prop 1: roll and heave (pair 1) go
        ("A1,A2", 0b110011, "{A1}"),  # the tank experiment's pairs, pitch's broken
        ("props", 0b001111, "{A1, A2, A4, A6}"),  # whatever pairs 1 and 2 push
    ],
)
def test_the_authority_left_with_some_props_failed(authority: str, prop_ok: int, left: str) -> None:
    assert str(authority_left(authority, prop_ok)) == left
