"""The messages of section 3.2.2, plus type 9 for splitting (the paper's future work) and type 10.

Types 1 to 8 keep the paper's semantics in every method; m3lab's additions have their own
types: 9 (splits) and 10 (several placements in one notice, with `built_batch` above 1).
Types 11 to 15 are the error correction of section 3.5, between the assembly robots and the
scanning robot (the VI robot): placement reports, confirmations, and the auction of a missing
tile.

Every message carries {src, dst, type, seq, data}, and optionally the sender's boot `epoch`.
seq numbers the channel from src to dst (1, 2, 3, ...: `m3lab.coordinator.reliable`); an
acknowledgement (type 7) names the seq it acknowledges in its data, and it and the start and
end broadcasts carry seq 0 (UNSEQUENCED): they are repeated, not retransmitted. A signature is
the transport's (it wraps the encoded message), so the envelope here needs no field for it; the
epoch is left out of `to_dict` when unset, so logs written before it read the same.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class MsgType(IntEnum):
    BUILT = 1             # sender built a node: (node,)
    TRADE_REQUEST = 2     # request to take nodes: (k, head, ..., k nodes)
    TRADE_ANSWER = 3      # answer to a trade or split request: (yes 1 / no 0, request seq)
    NODES_RECEIVED = 4    # sender received nodes: (node, parent, node, parent, ...); parent -1 = new root
    NODES_LOST = 5        # sender gave nodes away: (k, nodes...)
    SUPPORT_BUILT = 6     # built a support of a node the receiver holds: (built node, supported node)
    ACK = 7               # acknowledgement: (acknowledged seq,)
    CONFIRM_REQUEST = 8   # is this node built? then resend type 1: (node, asking robot)
    SPLIT_REQUEST = 9     # split: (0,) ask; (3, c) ask for a tile with more than c above it; (1, seq, k, head, (node, parent) x k-1, m, built supports...) offer; (2, seq, busy) no
    BUILT_LIST = 10       # m3lab's: sender built these nodes (node, node, ...), with built_batch > 1
    PLACED_REPORT = 11    # section 3.5, robot -> VI: I placed this node: (node,); (node, LOOK_AGAIN): it seems gone, look again
    SENSED_PRESENT = 12   # VI -> every robot: these nodes are seen in place (q^s = 1): (nodes...)
    MISSING = 13          # VI -> every robot: this node is missing (q_i q^s_i = -1); bid for it: (node, round)
    BID = 14              # robot -> VI: (node, round, bid in ms) or (node, round) for no bid (I have finished)
    AWARD = 15            # VI -> every robot: (node, round, winning robot)
    COMPLETE = 16         # VI -> every robot: every tile is seen in place; robots may finish: ()
    ROBOT_FAILED = 17     # VI -> every live robot: (robot, round): declared failed; hold trades, answer type 18.
                          #   Unsequenced to the robot itself, if it is heard again: you were declared failed, stop
    OWNED = 18            # robot -> VI: (round, tiles...): my unbuilt tiles, once nothing is on its way to me
    CLAIMS_CLOSED = 19    # VI -> every live robot: (round,): the failed robot's tiles are known; trade again
    START = 100           # broadcast: start building
    END = 101             # broadcast: the robots known to have finished: (ids...)
    HEARTBEAT = 102       # robot -> N1 and VI, unsequenced, never acked: I am alive (m3lab.coordinator.failure): ()


UNSEQUENCED = 0
BROADCAST_START = -1
BROADCAST_END = -2
NO_PARENT = -1
LOOK_AGAIN = 1   # a type 11's second field: not a placement, a robot's look found the tile gone

#: types sent point to point and acknowledged; these are the ones counted in messages_sent
POINT_TO_POINT = frozenset({MsgType.BUILT, MsgType.TRADE_REQUEST, MsgType.TRADE_ANSWER, MsgType.NODES_RECEIVED,
                            MsgType.NODES_LOST, MsgType.SUPPORT_BUILT, MsgType.CONFIRM_REQUEST,
                            MsgType.SPLIT_REQUEST, MsgType.BUILT_LIST})
#: section 3.5's error correction, and the hand-over of a failed robot's tiles with trading
#: (m3lab.coordinator.failure): sent point to point and acknowledged, counted apart
ERROR_CORRECTION = frozenset({MsgType.PLACED_REPORT, MsgType.SENSED_PRESENT, MsgType.MISSING, MsgType.BID, MsgType.AWARD,
                              MsgType.COMPLETE, MsgType.ROBOT_FAILED, MsgType.OWNED, MsgType.CLAIMS_CLOSED})


@dataclass(frozen=True, slots=True)
class Message:
    src: int
    dst: int
    type: MsgType
    seq: int
    data: tuple[int, ...] = ()
    epoch: int | None = None   # the sender's boot epoch, when its runtime stamps one

    @property
    def is_broadcast(self) -> bool:
        return self.type in (MsgType.START, MsgType.END)

    def to_dict(self) -> dict:
        d = {"src": self.src, "dst": self.dst, "type": int(self.type), "seq": self.seq, "data": list(self.data)}
        if self.epoch is not None:
            d["epoch"] = self.epoch
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Message":
        epoch = d.get("epoch")
        return cls(int(d["src"]), int(d["dst"]), MsgType(int(d["type"])), int(d["seq"]), tuple(int(x) for x in d["data"]),
                   None if epoch is None else int(epoch))
