"""Seeing fields and plans: meshcat replays of robot paths and matplotlib figures."""
