"""Spinoza: trinocular stereo mapping, wavefront planning and exploration in a simulated world."""

__version__ = "0.1.0"
