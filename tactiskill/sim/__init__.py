"""Simulation foundation: the Inspire hand models, scene and object assembly, the batched MuJoCo
backend and the quaternion geometry (numpy and torch) every layer above uses."""
