"""Peer planners from other libraries, wrapped as mrd planners (optional extra ``peers``; docs/peers.md).

Nothing here imports a peer library at import time: ``mrd`` works without them, and constructing a peer
planner without its library raises MrdError naming the extra to install.
"""

from __future__ import annotations

from mrd.peers.pymapf_adapter import ALGORITHMS, PeerRobot, PeerSolve, PymapfPlanner, make_peer_planner

PEER_PLANNERS: tuple[str, ...] = tuple(ALGORITHMS)
"""Names registered in ``mrd.simulate.PLANNERS``."""

__all__ = ["PEER_PLANNERS", "PeerRobot", "PeerSolve", "PymapfPlanner", "make_peer_planner"]
