"""pas: occlusion-aware crowd navigation that uses observed people as sensors.

Layers, each importing only the ones above it (``tests/test_layers.py`` checks this):

- ``pas.util``, ``pas.config``, ``pas.resources``: shared helpers, the typed configuration schema
  and its loader, the shipped files (presets, message definitions, launch files, policies).
- ``pas._core`` (C++) and ``pas.sim``: ORCA, laser, grids, the batched env, Gymnasium envs,
  the ORCA robot policy.
- ``pas.eval.episodes``, ``pas.eval.metrics``: the episode runner and the paper's metrics.
- ``pas.learn``: networks, PPO, the agent, training, pre-training, selection.
- ``pas.eval`` (command lines), ``pas.deploy``, ``pas.experiments``: evaluation and pictures,
  export / LCM / inference, sweeps.

The command lines are ``python -m pas.<name>`` (``pas/<name>.py`` hands over to the module of
its layer): bench, evaluate, faults, render, table, report, pretrain, train, select,
export, infer, lcm_tools, sweep; ``python -m pas`` lists them.
"""

__version__ = "0.1.0"
