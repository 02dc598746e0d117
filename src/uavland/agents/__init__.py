"""The agents: DDPG, TD3, SAC (learned temperature) and SAC-V (the paper's V-network form).

Each algorithm is a module with the same five names: ``State``, ``init(config, key, obs_size,
action_size)``, ``explore(config, state, obs, key)``, ``update(config, state, batch, key) ->
(state, metrics)`` and ``optimizers(config)``, each network's optax optimiser, built from the
config there only, for both ``init`` and ``update`` (``State`` holds their ``optax.OptState``s).
``ALGORITHMS`` is the registry of them: one ``Algorithm`` per name of
``uavland.agents.names.ALGORITHMS``, with its module, its config class and how its actor gives
the deterministic action. Everything else is shared: ``networks``, ``replay``, ``common``; the two
training paths ``fast`` (the embedded simulator, one compiled function, vmappable over seeds) and
``general`` (any Gymnasium env, step by step); ``checkpoint`` and ``run_log``.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType

import numpy as np

from uavland.agents import ddpg, networks, sac, sac_v, td3
from uavland.agents.config import (
    AGENT_CONFIGS,
    AgentConfig,
    DDPGConfig,
    SACConfig,
    SACVConfig,
    TD3Config,
    TrainConfig,
    default_config,
)


@dataclass(frozen=True)
class Algorithm:
    """One learning algorithm: the module of its ``State``, ``init``, ``explore`` and ``update``,
    its config class, and the kind of its actor."""

    module: ModuleType
    config: type[AgentConfig]
    #: The actor outputs the mean and log-std of a tanh-squashed Gaussian (SAC, SAC-V), and its
    #: deterministic action is tanh of the mean; otherwise (DDPG, TD3) it is tanh of every output.
    gaussian_actor: bool

    @property
    def init(self):
        return self.module.init

    @property
    def explore(self):
        return self.module.explore

    @property
    def update(self):
        return self.module.update

    @property
    def optimizers(self):
        return self.module.optimizers

    def act(self, actor, obs):
        """The deterministic action in [-1, 1] of the actor's layers ``actor`` (evaluation and
        deployment fly it)."""
        return networks.policy_action(actor, obs, self.gaussian_actor)

    def deployed_layers(self, actor) -> list[tuple[np.ndarray, np.ndarray]]:
        """The actor as numpy ``(w, b)`` layers whose tanh output is ``act``: a Gaussian actor's
        last layer cut to its mean head."""
        layers = [(np.asarray(layer["w"]), np.asarray(layer["b"])) for layer in actor]
        if self.gaussian_actor:
            w, b = layers[-1]
            half = b.shape[0] // 2
            layers[-1] = (w[:, :half], b[:half])
        return layers


#: name -> its algorithm; the names are ``uavland.agents.names.ALGORITHMS`` (a test keeps them equal).
ALGORITHMS: dict[str, Algorithm] = {
    "ddpg": Algorithm(ddpg, DDPGConfig, gaussian_actor=False),
    "td3": Algorithm(td3, TD3Config, gaussian_actor=False),
    "sac": Algorithm(sac, SACConfig, gaussian_actor=True),
    "sac-v": Algorithm(sac_v, SACVConfig, gaussian_actor=True),
}


def algorithm(name: str) -> Algorithm:
    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; valid: {sorted(ALGORITHMS)}")
    return ALGORITHMS[name]


__all__ = [
    "AGENT_CONFIGS", "ALGORITHMS", "AgentConfig", "Algorithm", "DDPGConfig", "SACConfig", "SACVConfig",
    "TD3Config", "TrainConfig", "algorithm", "default_config",
]  # fmt: skip
