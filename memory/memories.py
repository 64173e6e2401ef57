"""The crowd memories in one import: the protocol, the OLM alone, PUM and PPUM.

Kept so that ``from memory.memories import ...`` works as it did; each name lives in its own module:

- :mod:`memory.crowd_memory` — :class:`CrowdMemory`, what every memory offers (estimate,
  distribution, observe; the BPA modes; the tracker warm-up);
- :mod:`memory.offline` — the off-line memory :class:`OfflineMemory` and its count models
  (:class:`CountModel`, :class:`StaticCounts`);
- :mod:`memory.offline_only` — :class:`OfflineOnly`, the OLM alone as a memory;
- :mod:`memory.pum` — :class:`PUM`, the paper's predecessor;
- :mod:`memory.ppum` — :class:`PPUM` (Algorithm 1) and its :data:`NORMALISERS`; its docstring
  states our reading of the fusion where the paper is silent.
"""

from memory.crowd_memory import CrowdMemory
from memory.offline import CountModel, OfflineMemory, StaticCounts
from memory.offline_only import OfflineOnly
from memory.ppum import NORMALISERS, PPUM
from memory.pum import PUM

__all__ = [
    "CrowdMemory",
    "CountModel",
    "StaticCounts",
    "OfflineMemory",
    "OfflineOnly",
    "PUM",
    "PPUM",
    "NORMALISERS",
]
