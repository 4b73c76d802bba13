"""The one truth of a simulated lab: robots' bodies, tiles, caches and the structure (`World`).

The simulated devices (m3lab.mocks.fake_lab) move and sense it; the sensors' renderers and the
live view read it through `World.snapshot()` (m3lab.world.snapshot). Code under test never
reads it: drivers see bytes, agents messages, perception frames.
"""

from m3lab.world.snapshot import RobotSnapshot, TileSnapshot, WorldSnapshot
from m3lab.world.world import World

__all__ = ["World", "WorldSnapshot", "RobotSnapshot", "TileSnapshot"]
