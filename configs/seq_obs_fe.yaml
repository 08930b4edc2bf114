# Seq-OBS-FE: plain CNN (upstream Sensor_CNN_seq, 4 input channels) on the 4-frame observation
# stack. Upstream's version silently fed one frame; this one really stacks T_O = 4.
# Paper / upstream hyperparameters (SPEC section 4, upstream notes 4-5): every default lives in
# python/pas/config.py (12 envs x 30 steps, 5 epochs, 2 minibatches of 6 whole-env sequences,
# clip 0.2 also on the value, lr 1e-5, 15e6 steps); this file states the method and its inputs.
method: seq-obs-fe
env:
  obs_frames: 4
model:
  encoder: cnn
  grid_input: obs
  sequence: true
  channels: [32, 64, 128, 64, 32]
ppo:
  total_steps: 15000000
