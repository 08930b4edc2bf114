# OBS-FE: plain CNN feature extractor (upstream Sensor_CNN) on the current observation grid O_t.
# Paper / upstream hyperparameters (SPEC section 4, upstream notes 4-5): every default lives in
# python/pas/config.py (12 envs x 30 steps, 5 epochs, 2 minibatches of 6 whole-env sequences,
# clip 0.2 also on the value, lr 1e-5, 15e6 steps); this file states the method and its inputs.
method: obs-fe
model:
  encoder: cnn
  grid_input: obs
  sequence: false                 # current frame only (the last of the env's stack)
  channels: [32, 64, 128, 64, 32]
ppo:
  total_steps: 15000000
