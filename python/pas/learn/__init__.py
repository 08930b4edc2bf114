"""The learning layer: networks, PPO, the agent contract, training, pre-training, selection.

- ``pas.learn.models``: GT-VAE, the PaS encoder, the recurrent actor-critic.
- ``pas.learn.ppo``: losses, GAE, rollout storage.
- ``pas.learn.agent``: a trained policy, how it acts on env observations, its validation.
- ``pas.learn.rollout``: rollout collection (the training envs and their episodes in flight).
- ``pas.learn.update``: advantages and the PPO update.
- ``pas.learn.checkpoints``: checkpoint files, the top-k folder, RNG state, progress.csv.
- ``pas.learn.train``: recurrent PPO wiring the pieces (``python -m pas.train``).
- ``pas.learn.pretrain``: GT-VAE pre-training.
- ``pas.learn.select``: re-validation of a run's best checkpoints.

Imports ``pas.sim`` and the evaluation library (``pas.eval.episodes``, ``pas.eval.metrics``),
never an evaluation or deployment command line.
"""
