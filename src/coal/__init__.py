"""coal: coalitional model predictive control (Fele, Maestre & Camacho, ACC 2015).

The core, in the order data flows through it::

    config, scheme -> network -> qp / polish -> mpc -> bank -> coalitions -> bargaining
                   -> controller -> simulate -> results

A user building on the package needs only what is exported here: build a
network (:func:`grid_network`, :meth:`FlowNetwork.from_links`,
:func:`load_network`), a configuration (:func:`load_config`), and call
:func:`simulate`, or step a :class:`CoalitionalController` yourself. The
replication study (Table I, the claims, the calibration, the robustness sweep,
the figures) lives in :mod:`coal.study`, which the core never imports.
"""

from coal._version import __version__
from coal.bank import ControllerBank
from coal.bargaining import BargainingEvent, register_criterion, register_pairing
from coal.coalitions import Coalition
from coal.config import Config, ConfigError, load_config
from coal.controller import CoalitionalController, ControlStep
from coal.mpc import MPCSolution, PlayerMPC, SolverError
from coal.network import Flow, FlowNetwork, NetworkError, grid_network, load_network
from coal.results import SimulationResult
from coal.scheme import SCHEMES, Scheme, SchemeError
from coal.simulate import simulate

__all__ = [
    "SCHEMES",
    "BargainingEvent",
    "Coalition",
    "CoalitionalController",
    "Config",
    "ConfigError",
    "ControlStep",
    "ControllerBank",
    "Flow",
    "FlowNetwork",
    "MPCSolution",
    "NetworkError",
    "PlayerMPC",
    "Scheme",
    "SchemeError",
    "SimulationResult",
    "SolverError",
    "__version__",
    "grid_network",
    "load_config",
    "load_network",
    "register_criterion",
    "register_pairing",
    "simulate",
]
