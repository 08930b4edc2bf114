"""The learning layer: networks, PPO, the agent contract, training, pre-training, selection.

- ``pas.learn.models``: GT-VAE, the PaS encoder, the recurrent actor-critic.
- ``pas.learn.ppo``: losses, GAE, rollout storage.
- ``pas.learn.agent``: a trained policy and how it acts on env observations.
- ``pas.learn.checkpoints``: checkpoint files, the top-k folder, RNG state.
- ``pas.learn.train``: recurrent PPO (``python -m pas.train``).
- ``pas.learn.pretrain`` / ``pretrain_encoder``: GT-VAE and PaS-encoder pre-training.
- ``pas.learn.select``: re-validation of a run's best checkpoints.

Imports ``pas.sim`` and the evaluation library (``pas.eval.episodes``, ``pas.eval.metrics``),
never an evaluation or deployment command line.
"""
