# The paper's table at one budget this 2-core machine can run (docs/results/paper_table.md):
# every learned row is its method's file (inputs, frame stacks) followed by
# configs/quick_fast.yaml (the cheaper 50 x 50 frame of 0.2 m cells, the 8-16-32-16 networks,
# the fast loop with its actor thread, the learning-rate schedule), then the method's identity
# put back where quick_fast.yaml (written for pas-vae) sets it. The VAE rows share the converged
# GT-VAE of docs/results/paper_table/gt_vae/ (configs/gt_vae_fast_converged.yaml).
#   python -m pas.sweep --config configs/sweeps/table.yaml --out docs/results/paper_table/sweep \
#       --num-cpus 2 [--rows pas-vae]
#   python -m pas.paper_table docs/results/paper_table/sweep --out docs/results/paper_table.md
# 3e6 env steps per learned run: the least the table asks for. One run takes about 45 minutes
# here with both cores (training at ~1200 frames/s, validations, selection, the test), for 26
# learned runs; the sweep skips every finished run, so it can be run in pieces (--rows, --seeds)
# and picks up where it stopped.
# The paper's rows are the reference; our variants stand beside them as named ablations
# (method: the paper's row they vary), never in their place. pas.paper_table tests every row
# against the paper's PaS-VAE (pas-vae) and labels each row as the paper's or our ablation.
name: table
seeds: [0, 1, 2]
budget:
  total_steps: 3000000      # 2930 updates of 1024 frames; the learning rate decays over them
  eval_episodes: 500
  select_episodes: 400      # pas.select on seeds 100..499 picks each run's checkpoint, as for
                            # the quick_fast results (docs/results/quick_fast/)
eval:
  num_envs: 50
  is_stride: 5              # image similarity on every 5th step
resources:                  # one run at a time: its learner and its actor thread take both cores
  num_cpus: 2
  num_gpus: 0
max_retries: 1
gt_vae:
  checkpoint: docs/results/paper_table/gt_vae/gt_vae.pt
overrides:
  env:
    grid: {size: 50, resolution: 0.2}   # every row, the ORCA rows' O_t image similarity too
  train:
    val_interval: 45        # 66 validations in 3e6 steps, as quick_fast's 66 in 1e6
    checkpoint_interval: 15
methods:
  # Model-based rows with today's robot ORCA (the humans' settings, preferred speed 2 m/s).
  gt-orca:
    config: [configs/paper.yaml]
    seeds: [0]              # deterministic on the test seeds: one run is the row
  obs-orca:
    config: [configs/paper.yaml]
    seeds: [0]
  # The same with CrowdNav's robot ORCA defaults (safety space 0, preferred speed 1 m/s,
  # 10 neighbours, time horizons 5 s), what most papers of this family compare against.
  gt-orca-crowdnav:
    method: gt-orca
    config: [configs/paper.yaml, configs/robot_orca_crowdnav.yaml]
    seeds: [0]
  obs-orca-crowdnav:
    method: obs-orca
    config: [configs/paper.yaml, configs/robot_orca_crowdnav.yaml]
    seeds: [0]
  obs-fe:
    config: [configs/obs_fe.yaml, configs/quick_fast.yaml]
    overrides:
      model: {encoder: cnn, grid_input: obs, sequence: false}
  gt-fe:
    config: [configs/gt_fe.yaml, configs/quick_fast.yaml]
    overrides:
      model: {encoder: cnn, grid_input: gt, sequence: false}
  seq-obs-fe:
    config: [configs/seq_obs_fe.yaml, configs/quick_fast.yaml]
    overrides:
      model: {encoder: cnn, grid_input: obs, sequence: true}
  seq-gt-fe:
    config: [configs/seq_gt_fe.yaml, configs/quick_fast.yaml]
    overrides:
      model: {encoder: cnn, grid_input: gt, sequence: true}
  # The paper's PaS-VAE, the reference of the table's paired tests: one stream, the encoder
  # trained jointly by the RL, PaS and KL losses, the policy reads z only (quick_fast's own
  # method). Seed 0 is the first run of the table (90.6% success); its decoded estimate scored
  # worse than the raw O_t (docs/results/paper_table/README.md, "The PaS encoder's teacher").
  pas-vae:
    config: [configs/quick_fast.yaml]
  # Our ablation, not a row of the paper: the same latent with the encoder learning from the PaS
  # losses only (ppo.rl_trains_encoder false), so that its estimate beats O_t. Two seeds (both
  # below every two-stream seed); its third was not run.
  pas-vae-detached:
    method: pas-vae
    config: [configs/quick_fast.yaml]
    seeds: [0, 1]
    overrides:
      ppo: {rl_trains_encoder: false}
  # Our ablation: the detached latent (so the same estimate), with the policy also reading the
  # stack through a CNN of its own that only the RL trains (model.rl_features)
  # (docs/results/paper_table/README.md, "Two streams").
  pas-vae-two-stream:
    method: pas-vae
    config: [configs/quick_fast.yaml]
    overrides:
      model: {rl_features: true}
      ppo: {rl_trains_encoder: false}
  # The paper's Seq-GT-VAE, the oracle: the paper's PaS-VAE (one stream, encoder trained
  # jointly) fed the stack of the last 4 ground-truth grids G_t.
  seq-gt-vae:
    config: [configs/seq_gt_vae.yaml, configs/quick_fast.yaml]
    overrides:
      model: {encoder: vae, grid_input: gt, sequence: true}
  # Our ablation: the oracle with pas-vae-two-stream's two streams (the detached latent of G_t
  # beside a CNN of the policy's own over the same ground-truth stack), so that it differs from
  # pas-vae-two-stream only in what it sees.
  seq-gt-vae-two-stream:
    method: seq-gt-vae
    config: [configs/seq_gt_vae.yaml, configs/quick_fast.yaml]
    overrides:
      model: {encoder: vae, grid_input: gt, sequence: true, rl_features: true}
      ppo: {rl_trains_encoder: false}
