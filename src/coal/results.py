"""The result record of one closed-loop simulation, and its JSON form.

A result is written atomically (a temporary file in the same folder, then
``os.replace``), so an interrupted run never leaves a half-written JSON that
looks valid.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coal.bargaining import BargainingEvent
from coal.network import FlowNetwork, grid_network
from coal.scheme import Scheme

__all__ = ["FORMAT_VERSION", "SimulationResult", "atomic_write_bytes", "atomic_write_text"]

#: Bumped whenever the JSON layout changes. 2: the result carries its network.
#: Version 1 files (the paper's grid, no topology) are still read.
FORMAT_VERSION = 2


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and an atomic rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp creates the file 0600; give it the mode a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and an atomic rename."""
    atomic_write_bytes(path, text.encode("utf-8"))


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Everything one closed-loop run produced.

    Attributes
    ----------
    scheme
        The control scheme (rule and cooperation-cost index).
    config
        The full resolved configuration. With a custom network its grid keys
        (``grid_size``, ``input_max``, ``source_max``) are ``None``.
    network
        The plant the run controlled: nodes, flows, links, sources, sinks, positions.
    states
        ``x(0) ... x(T)``, shape ``(T + 1, M)``.
    inputs
        Applied flows ``u(0) ... u(T-1)``, shape ``(T, n_flows)``.
    flow_labels
        Name of each flow column, e.g. ``'u(0->1)'``.
    stage_cost
        Per node and step, ``q (x_i(k) - x-bar)^2 + r |u_i(k)|^2`` over the
        flows node ``i`` owns; shape ``(T, M)``.
    coop_cost
        Cooperation cost paid at each step, shape ``(T,)``. With
        ``standing_chi: index`` every coalition pays its internal chi at every
        step (index (a): ``|P|^2``, (b): ``n_l``); with ``standing_chi: zero`` each
        merger pays its ``chi12`` once, at the step it forms.
    players
        For each step and node, the smallest node of the player that controlled
        it at that step; shape ``(T, M)``.
    links
        Enabled data links at each step.
    events
        Every bargaining event, in order.
    accumulated_cost
        ``sum_{k=0}^{T-1} l(k)`` of eq. (16) over all nodes and flows.
    accumulated_cost_with_chi
        ``accumulated_cost + sum(coop_cost)``.
    solver
        Counters: QPs solved, cvxpy compilations, the most QPs of any one step,
        polished solutions rejected.

    """

    scheme: Scheme
    config: dict[str, Any]
    network: FlowNetwork
    states: NDArray[np.float64]
    inputs: NDArray[np.float64]
    flow_labels: list[str]
    stage_cost: NDArray[np.float64]
    coop_cost: NDArray[np.float64]
    players: NDArray[np.int64]
    links: list[list[tuple[int, int]]]
    events: list[BargainingEvent]
    accumulated_cost: float
    accumulated_cost_with_chi: float
    solver: dict[str, int] = field(default_factory=dict)
    version: str = ""

    @property
    def label(self) -> str:
        """Table label, e.g. ``'COO(b)'`` or ``'CEN'``."""
        return self.scheme.label

    @property
    def table_cost(self) -> float:
        """The accumulated cost that Table I reports, as chosen by ``config['table_cost']``."""
        if self.config.get("table_cost") == "stage_plus_chi":
            return self.accumulated_cost_with_chi
        return self.accumulated_cost

    @property
    def n_enabled_links(self) -> NDArray[np.int64]:
        """Number of enabled links at each step."""
        return np.array([len(step) for step in self.links], dtype=np.int64)

    def to_dict(self) -> dict[str, Any]:
        """Plain, JSON-serialisable dict."""
        return {
            "format_version": FORMAT_VERSION,
            "coal_version": self.version,
            "scheme": self.scheme.rule,
            "cost": self.scheme.cost,
            "label": self.label,
            "accumulated_cost": self.accumulated_cost,
            "accumulated_cost_with_chi": self.accumulated_cost_with_chi,
            "solver": dict(self.solver),
            "config": dict(self.config),
            "network": self.network.to_dict(),
            "flow_labels": list(self.flow_labels),
            "states": self.states.tolist(),
            "inputs": self.inputs.tolist(),
            "stage_cost": self.stage_cost.tolist(),
            "coop_cost": self.coop_cost.tolist(),
            "players": self.players.tolist(),
            "links": [[list(link) for link in step] for step in self.links],
            "events": [e.to_dict() for e in self.events],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SimulationResult:
        """Inverse of :meth:`to_dict`."""
        version = d.get("format_version")
        if version == 1:  # the paper's grid, as the config describes it
            c = d["config"]
            network = grid_network(
                int(c["grid_size"]), float(c["sampling_time"]), c["input_max"], c["source_max"]
            )
        elif version == FORMAT_VERSION:
            network = FlowNetwork.from_dict(d["network"])
        else:
            raise ValueError(
                f"result format_version {version!r} is not one of 1, {FORMAT_VERSION}; "
                "rerun the simulation"
            )
        M = len(d["states"][0])
        T = len(d["stage_cost"])
        return cls(
            scheme=Scheme.of(d["scheme"], d["cost"]),
            config=dict(d["config"]),
            network=network,
            states=np.asarray(d["states"], dtype=float).reshape(T + 1, M),
            inputs=np.asarray(d["inputs"], dtype=float).reshape(T, len(d["flow_labels"])),
            flow_labels=list(d["flow_labels"]),
            stage_cost=np.asarray(d["stage_cost"], dtype=float).reshape(T, M),
            coop_cost=np.asarray(d["coop_cost"], dtype=float).reshape(T),
            players=np.asarray(d["players"], dtype=np.int64).reshape(T, M),
            links=[[(int(a), int(b)) for a, b in step] for step in d["links"]],
            events=[BargainingEvent.from_dict(e) for e in d["events"]],
            accumulated_cost=float(d["accumulated_cost"]),
            accumulated_cost_with_chi=float(d["accumulated_cost_with_chi"]),
            solver={k: int(v) for k, v in d["solver"].items()},
            version=str(d.get("coal_version", "")),
        )

    def to_json(self, path: str | Path) -> None:
        """Write the record as JSON, atomically."""
        atomic_write_text(path, json.dumps(self.to_dict(), indent=1, sort_keys=False) + "\n")

    @classmethod
    def from_json(cls, path: str | Path) -> SimulationResult:
        """Load a record written by :meth:`to_json`."""
        with Path(path).open() as fh:
            return cls.from_dict(json.load(fh))
