"""Sim-to-real: 12 -> 6 DoF retargeting, Inspire command mapping, the serial protocol, a safe player
and the export of hand commands and wrist delta poses."""
