"""Robust designs that need both mu-analysis and H-infinity synthesis (mu-synthesis,
worst-case gain, robust-performance margin)."""
