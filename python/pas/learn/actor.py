"""Sampling and learning at the same time (``train.async_collect``): an actor thread collects
rollout k+1 while the learner updates on rollout k.

``BackgroundCollector`` owns an actor copy of the model and two ``RolloutStorage``. ``start``
copies the learner's weights and buffers into the actor model tensor by tensor (``copy_``, no
Python objects in between) and runs ``RolloutCollector.collect`` in a thread into the spare
storage; ``wait`` joins it and hands that storage over. The env step (C++) and the torch ops
release the GIL, so the two sides run on two cores.

Policy lag: rollout k+1 is acted with the weights before update k, so update k+1 starts one
update after the weights that acted. The PPO ratio and the value clip use the stored behaviour
log-probabilities and values, the GAE the stored values; the GRU states and episode starts are
the collector's, carried across rollouts as in the synchronous loop. The learner never touches
the global torch RNG (minibatches are shuffled by their own generator), so the actor's samples
and the run do not depend on how the threads interleave.

Resume is exact as in the synchronous loop: a checkpoint waits for the rollout in flight and
stores it (``state_dict``) with the collector's state after it; the resumed run trains on it
first.
"""

from __future__ import annotations

import threading

import torch

from pas.learn.ppo.storage import RolloutStorage
from pas.learn.rollout import RolloutCollector

__all__ = ["BackgroundCollector"]


class BackgroundCollector:
    """Rollouts collected in a thread with a snapshot of the learner's weights."""

    def __init__(self, collector: RolloutCollector, actor_model,
                 storages: tuple[RolloutStorage, RolloutStorage]):
        self.collector, self.actor = collector, actor_model
        self.storages = storages
        self.next = 0  # the storage the next rollout goes into
        self.thread: threading.Thread | None = None
        self.done: tuple[RolloutStorage, dict] | None = None
        self.error: BaseException | None = None
        self.frozen_copied = False  # the frozen GT-VAE: the same on both sides, copied once

    @torch.no_grad()
    def sync_weights(self, model) -> None:
        """The learner's parameters and buffers (BatchNorm statistics) into the actor model."""
        theirs = model.state_dict()
        for name, dst in self.actor.state_dict().items():
            if self.frozen_copied and name.startswith("gt_vae."):
                continue
            dst.copy_(theirs[name])
        self.frozen_copied = True

    @property
    def running(self) -> bool:
        return self.thread is not None

    def start(self, model) -> None:
        """Snapshot of `model`'s weights, then collection of the next rollout in a thread."""
        if self.thread is not None or self.done is not None:
            raise RuntimeError("the previous rollout was not handed over")
        self.sync_weights(model)
        storage = self.storages[self.next]
        self.next = 1 - self.next
        def work():
            try:
                torch.set_num_threads(1)  # one core per side
                torch.set_flush_denormal(True)  # as the learner (pas.learn.agent.configure_torch)
                self.done = (storage, self.collector.collect(self.actor, storage))
            except BaseException as error:  # handed to the learner in wait()
                self.error = error

        self.thread = threading.Thread(target=work, name="pas-actor", daemon=True)
        self.thread.start()

    def finish(self) -> None:
        """Waits for the rollout in flight (the collector's state is then safe to read)."""
        if self.thread is not None:
            self.thread.join()
            self.thread = None
        if self.error is not None:
            error, self.error = self.error, None
            raise error

    def state_dict(self) -> dict | None:
        """The rollout collected and not yet handed over (after ``finish``), or None."""
        if self.thread is not None:
            raise RuntimeError("a rollout is in flight: finish() first")
        if self.done is None:
            return None
        storage, result = self.done
        return {"storage": storage.state_dict(), "result": dict(result)}

    def load_state_dict(self, state: dict) -> None:
        """Takes a rollout of ``state_dict`` as the one collected: the next ``wait`` hands it
        over, as it would have in the run the checkpoint was taken from."""
        storage = self.storages[0]
        storage.load_state_dict(state["storage"])
        self.done, self.next = (storage, dict(state["result"])), 1

    def wait(self) -> tuple[RolloutStorage, dict]:
        """The rollout collected: its storage and ``collect``'s result."""
        self.finish()
        if self.done is None:
            raise RuntimeError("no rollout was started")
        done, self.done = self.done, None
        return done
