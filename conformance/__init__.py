"""Checks any vehicle on a serial port against docs/protocol.md's "Vehicle behaviour" section."""

from .checks import CHECKS, CheckResult, run_suite

__all__ = ["CHECKS", "CheckResult", "run_suite"]
