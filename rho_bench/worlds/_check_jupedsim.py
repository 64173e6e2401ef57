"""Refuse, in one clear line, to import the worlds floor without JuPedSim (the crowd simulator).

rho-bench installs ``jupedsim`` with ``--no-deps`` (its declared PySide6 and VTK serve only its viewer,
which rho-bench never opens; the libraries ``import jupedsim`` needs are rho-bench's own
dependencies), so a set-up that skipped that step has no ``jupedsim``. Imported first by
:mod:`rho_bench.worlds`; looks the package up without importing it.
"""

from __future__ import annotations

import importlib.util

__all__ = ["INSTALL_JUPEDSIM", "MISSING_JUPEDSIM"]

#: The command that installs it.
INSTALL_JUPEDSIM = "pip install --no-deps 'jupedsim>=1.2'"
#: The error message when it is absent.
MISSING_JUPEDSIM = (
    f"jupedsim (the crowd simulator) is not installed; install it with: {INSTALL_JUPEDSIM} "
    "(no deps: the viewer's PySide6 and VTK are not needed)"
)

if importlib.util.find_spec("jupedsim") is None:
    raise ModuleNotFoundError(MISSING_JUPEDSIM, name="jupedsim")
