"""Where rho-bench keeps its on-disk caches: :mod:`memory.cache_location`, re-exported here.

The rule moved down to :mod:`memory`, the lowest layer, with the C compiler (:mod:`solvers.c_compiler`):
the memory's compiled loops cache their library in the same folder as the back-ends and the worlds.
"""

from memory.cache_location import ENV_DIR, ENV_OFF, TRUE_VALUES, artefact_dir, cache_root

__all__ = ["ENV_DIR", "ENV_OFF", "TRUE_VALUES", "artefact_dir", "cache_root"]
