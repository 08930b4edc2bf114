"""How much of each part's gradient comes from the policy loss and how much from the value loss.

    python bench/grad_split.py --checkpoint runs/lr15_s0/top/step_000506880.pt \\
        [--config configs/quick.yaml] [--steps 3072] [--set KEY=VALUE ...]

Runs ``pas.train`` from the checkpoint's weights (``--init-from``) for a few updates into a
scratch folder. In every PPO minibatch it takes, before the step, the gradient norm of the
clipped policy loss and of ``vf_coef x`` value loss separately on four parts: the grid encoder,
the trunk shared by actor and critic (state embedding, GRU input, GRU, GRU output), the actor
and the critic. It prints the median of each over the minibatches that reach the part (for the
encoder, only the epochs that run it: ``ppo.encoder_epochs``). Extra ``--set`` overrides go to
``pas.train``.
"""

from __future__ import annotations

import argparse
import collections
import statistics
import tempfile

import torch

import pas.learn.train as train
from pas.config import load_config
from pas.learn.models.policy import RecurrentActorCritic


def parts(model: RecurrentActorCritic) -> dict:
    return {"encoder": list(model.encoder.parameters()),
            "trunk": [p for m in (model.state_embed, model.rnn_in, model.gru, model.rnn_out)
                      for p in m.parameters()],
            "actor": list(model.actor.parameters()) + list(model.action_mean.parameters()),
            "critic": list(model.critic.parameters()) + list(model.critic_linear.parameters())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", required=True, help="a run folder or .pt file")
    ap.add_argument("--config", default="configs/quick.yaml")
    ap.add_argument("--steps", type=int, default=3072, help="env steps to train for")
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE")
    args = ap.parse_args(argv)

    norms = collections.defaultdict(list)
    seen = {}
    policy_loss, value_loss, evaluate = train.policy_loss, train.value_loss, \
        RecurrentActorCritic.evaluate

    def evaluate_hook(self, *a, **k):
        seen["model"] = self
        return evaluate(self, *a, **k)

    def policy_hook(*a, **k):
        out = policy_loss(*a, **k)
        seen["pg"] = out[0]
        return out

    def value_hook(*a, **k):
        v = value_loss(*a, **k)
        for part, params in parts(seen["model"]).items():
            for name, loss in (("policy", seen["pg"]), ("value", seen["vf_coef"] * v)):
                grads = torch.autograd.grad(loss, params, retain_graph=True, allow_unused=True)
                sq = sum(float(g.pow(2).sum()) for g in grads if g is not None)
                norms[(part, name)].append(sq ** 0.5)
        return v

    train.policy_loss, train.value_loss = policy_hook, value_hook
    RecurrentActorCritic.evaluate = evaluate_hook
    with tempfile.TemporaryDirectory() as out:
        seen["vf_coef"] = float(load_config([args.config], args.set).ppo.vf_coef)
        try:
            train.main(["--config", args.config, "--out", out, "--init-from", args.checkpoint,
                        "--total-steps", str(args.steps),
                        "--set", f"train.val_interval={10 ** 9}", *args.set])
        finally:
            train.policy_loss, train.value_loss = policy_loss, value_loss
            RecurrentActorCritic.evaluate = evaluate
    print(f"median gradient norm over {len(norms[('trunk', 'policy')])} minibatches")
    print(f"{'part':>8} {'policy':>9} {'value':>9} {'value/policy':>13}")
    for part in ("encoder", "trunk", "actor", "critic"):
        # only the minibatches that reach this part (the encoder: its epochs only)
        pairs = [(p, v) for p, v in zip(norms[(part, "policy")], norms[(part, "value")])
                 if p + v > 0] or [(0.0, 0.0)]
        p = statistics.median(x for x, _ in pairs)
        v = statistics.median(y for _, y in pairs)
        ratio = f"{v / p:13.2f}" if p > 0 else f"{'-':>13}"
        print(f"{part:>8} {p:9.4f} {v:9.4f} {ratio}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
