"""coal: coalitional model predictive control (Fele, Maestre & Camacho, ACC 2015).

Data flows one way through the modules::

    config -> network -> mpc -> coalitions -> bargaining -> simulate -> results
                                                       -> tables / figures / claims / check
"""

from coal.config import Config, ConfigError, load_config
from coal.network import FlowNetwork, grid_network
from coal.results import SimulationResult
from coal.simulate import SCHEMES, simulate

__version__ = "0.1.0"

__all__ = [
    "SCHEMES",
    "Config",
    "ConfigError",
    "FlowNetwork",
    "SimulationResult",
    "__version__",
    "grid_network",
    "load_config",
    "simulate",
]
