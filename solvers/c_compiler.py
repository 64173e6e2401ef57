"""The system C compiler and one cached shared library built from C source: :mod:`memory.c_compiler`.

Re-exported here, where the back-end families (:mod:`solvers.casadi.codegen`, :mod:`solvers.qp.kernels`)
import it: the module moved down to :mod:`memory`, the lowest layer, when the memory's sensor-rate
loops (:mod:`memory._ckernels`) began to compile C too, since no layer may import one above it.
"""

from memory.c_compiler import Compiler, find_compiler, load_compiled, shared_library

__all__ = ["Compiler", "find_compiler", "load_compiled", "shared_library"]
