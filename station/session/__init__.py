"""Scripted tank-test sessions: a TOML file in, a session folder out."""
