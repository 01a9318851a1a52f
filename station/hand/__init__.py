"""Flying the vehicle by hand: `scamp-station pilot`.

Two sticks (translation and rotation) are a stream of stick states (`sticks`), turned into
body rates and mixed into the six 8-bit commands (`mixer`); a direction the props left
cannot push is flown by a repeating Lie-bracket cycle of two they can
(`planning.bracket_cycles`); the flight (`flight`) streams the commands and follows the
vehicle's health; the session (`session`) meets the vehicle, arms, records the folder and
leaves it disarmed at zero.
Each input device is a thin adapter that feeds the stream: a file of timed stick states
(`scripted`), the keyboard on a Textual screen (`keys_app`), a gamepad through SDL
(`gamepad`).
"""
