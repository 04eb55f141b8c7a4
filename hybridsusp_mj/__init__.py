"""hybridsusp-mj: MuJoCo simulator of the hybrid suspension quarter-car test rig.

Start with :mod:`hybridsusp_mj.scenario` (``Scenario``, ``run_scenario``); the rig is built by
:mod:`hybridsusp_mj.rig`, stepped by :mod:`hybridsusp_mj.simulator`, and the command line is
:mod:`hybridsusp_mj.cli` (``hybridsusp --help``).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("hybridsusp-mj")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0+unknown"

from hybridsusp_mj.kernel_cache import (
    drop_stale_kernel_cache as _drop_stale_kernel_cache,
)

_drop_stale_kernel_cache()
