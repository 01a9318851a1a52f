"""Knowing the vehicle: its props and calibration measured through the link."""
