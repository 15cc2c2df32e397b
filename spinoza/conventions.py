"""Names both halves share: the rig's cameras and the stereo views' pixel offsets per unit disparity.

The simulation renders cameras by these names and the agent matches them; nothing here knows the
world. ``VIEW_OFFSETS[name]`` is the ideal rig's ``(ox, oy)``: ``ref(x, y) ~ view(x + ox d, y + oy d)``.
"""

from __future__ import annotations

CAMERA_NAMES = ("ref", "left", "top")
VIEW_OFFSETS: dict[str, tuple[float, float]] = {"left": (1.0, 0.0), "top": (0.0, 1.0)}
