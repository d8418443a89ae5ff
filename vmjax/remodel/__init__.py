"""Topology changes on the host: T1 neighbour exchanges and the wound's final collapse."""

from ._network import Network as Network
from ._network import TopologyError as TopologyError
from ._network import t1_positions as t1_positions
