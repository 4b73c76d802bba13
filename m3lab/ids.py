"""Robot ids as users see them: strings, one convention for output, JSON, logs, plots and flags.

Inside, agents and the simulator number the assembly robots 0..N-1 and give the scanning robot
index N (the wire format keeps small integers). At every edge a user sees, an index becomes an id
here and back: assembly robots are "1" to "N" as in the paper's tables, the scanning robot is
SCANNER_ID. A lab file's own ids replace these through `RobotIds.from_names`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from m3lab.errors import ConfigError

#: the scanning robot's id when no lab file names it
SCANNER_ID = "scanner"


@dataclass(frozen=True)
class RobotIds:
    """The mapping between internal indices (0..N-1 assembly, N scanning) and user-facing ids."""

    assembly: tuple[str, ...]
    scanner: str = SCANNER_ID

    @classmethod
    def default(cls, robots: int) -> "RobotIds":
        return cls(tuple(str(i + 1) for i in range(robots)))

    @classmethod
    def from_names(cls, assembly: Sequence[str], scanner: str = SCANNER_ID) -> "RobotIds":
        names = [*assembly, scanner]
        if len(set(names)) != len(names):
            raise ConfigError(f"robot ids must be unique: {names}")
        return cls(tuple(assembly), scanner)

    def name(self, index: int) -> str:
        """The user-facing id of internal index `index`."""
        if 0 <= index < len(self.assembly):
            return self.assembly[index]
        if index == len(self.assembly):
            return self.scanner
        raise ValueError(f"no robot with index {index}")

    def index(self, robot_id: str, where: str = "--robot") -> int:
        """The internal index of user-facing id `robot_id`; a ConfigError names `where` otherwise."""
        if robot_id in self.assembly:
            return self.assembly.index(robot_id)
        if robot_id == self.scanner:
            return len(self.assembly)
        known = ", ".join([*self.assembly, self.scanner])
        raise ConfigError(f"{where} {robot_id!r}: no such robot (known: {known})")


def robot_id(index: int) -> str:
    """The default user-facing id of assembly robot `index` (0 -> "1")."""
    return str(index + 1)
