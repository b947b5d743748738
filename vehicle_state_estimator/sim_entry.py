"""Console entry points of the optional simulator (the ``[sim]`` extra).

``vse-simulate`` and ``vse-make-sample-bags`` need commonroad-vehicle-models
(``vehiclemodels``); without it they say how to install it instead of failing with an
ImportError traceback. The node, vse-replay, vse-play and vse-benchmark never import it.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

MISSING = (
    "{prog}: the simulator needs commonroad-vehicle-models (module 'vehiclemodels'), "
    "an optional dependency: pip install 'vehicle_state_estimator[sim]' "
    "(or pip install commonroad-vehicle-models==3.0.2)"
)


def _available(prog: str) -> bool:
    try:
        importlib.import_module("vehiclemodels")
    except ImportError:
        print(MISSING.format(prog=prog), file=sys.stderr)
        return False
    return True


def simulate(argv: Sequence[str] | None = None) -> int:
    """``vse-simulate``: simulation.cli.main, or exit status 2 without the extra."""
    if not _available("vse-simulate"):
        return 2
    from vehicle_state_estimator.simulation import cli

    return cli.main(argv)


def make_sample_bags(argv: Sequence[str] | None = None) -> int:
    """``vse-make-sample-bags``: simulation.sample_suite.main, or 2 without the extra."""
    if not _available("vse-make-sample-bags"):
        return 2
    from vehicle_state_estimator.simulation import sample_suite

    return sample_suite.main(argv)
