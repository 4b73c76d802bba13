"""The settings of an assembly robot's coordinator: the paper's method by default
(`m3lab.coordinator.methods` names the presets)."""

from __future__ import annotations

from dataclasses import dataclass, field

from m3lab.coordinator.failure import FailureSettings
from m3lab.coordinator.reliable import RetrySettings
from m3lab.planning.trades import Trade, TradeWeights


@dataclass(frozen=True)
class AgentSettings:
    trading: bool = True
    split: bool = False
    split_ask: str = "n1n2"         # whom a robot with nothing left asks for a split: "n1" or "n1n2"
    w: float = 0.001                # weight of t_si in equation (1), per second
    weights: TradeWeights = field(default_factory=TradeWeights)
    below_average_factor: float = 2.0   # trade when below the N1 average by this many mean build times
    compare_with: str = "average"       # "average" (the paper) or "max": the busiest N1 neighbour
    hold_root: bool = True          # a robot left with only its root looks for work before building it
    built_batch: int = 1            # tell each N1 neighbour of my placements this many at a time (1: the paper)
    retry: RetrySettings = field(default_factory=RetrySettings)
    stuck_after_s: float = 30.0     # idle this long on a missing support before asking (type 8)
    refused_cooldown_s: float = 10.0
    end_repeat_s: float = 1.0       # a finished robot repeats its end broadcast this often
    grace_s: float = 30.0           # after learning that everyone finished, keep answering this long
    end_give_up_s: float = 900.0    # a finished robot that hears no end broadcast for this long stops
    start_repeats: int = 2
    cut_columns: bool = False       # a split may cut off the column I am placing in, when nothing else fits
    steal_urgent: bool = False      # before placing a tile few others wait on, ask an N1 neighbour for one more waited on
    steal_below: int = 1            # ... "few": at most this many tiles on the chain above mine (c_ki)
    steal_backlog: int = 2          # ... from a neighbour with at least this many such ready tiles in my model
    steal_wait_s: float = 0.1       # ... and wait this long for the answer before placing my own tile
    error_correction: bool = False  # section 3.5: report placements to the VI robot, build only on tiles it has seen
    bid_a_blocks: float = 1.0       # A of equation (2), in mean build times per supported block
    bid_b_s_per_m: float = 2.0      # B of equation (2): seconds per metre to the cache (the Create at 0.5 m/s)
    check_before_placing: bool = False  # with error correction, look at every spot first (rebuilds always are)
    look_before_rebuild: bool = True    # False: a robot with no sensor that sees the spot rebuilds on the scanning robot's word
    failure: FailureSettings | None = None  # heartbeats and failure detection (m3lab.coordinator.failure); None: off


@dataclass
class PendingTrade:
    seq: int
    trade: Trade
