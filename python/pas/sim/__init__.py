"""The simulation layer: the compiled core (``pas._core``) seen from Python.

- ``pas.sim.envs``: Gymnasium envs over the batched C++ core (registered on import).
- ``pas.sim.orca``: an RVO2-like ORCA simulator API.
- ``pas.sim.orca_policy``: the model-based robot (gt-orca, obs-orca) as a policy.

Imports only ``pas.config``, ``pas.util`` and ``pas._core``.
"""
