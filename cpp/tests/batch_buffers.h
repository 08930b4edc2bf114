// Test helper: the required output buffers of a BatchEnv (uint8 grids), owned and attached.
#pragma once

#include <cstdint>
#include <vector>

#include "pas/batch_env.h"

namespace pas::test_support {

struct RequiredBuffers {
  std::vector<std::uint8_t> obs, terminated, truncated;
  std::vector<float> state, reward, min_dist;
  std::vector<std::int32_t> info;

  // Allocates the buffers for env's batch and sets them on it.
  explicit RequiredBuffers(BatchEnv& env) {
    const EnvParams& p = env.params();
    const std::size_t n = env.num_envs();
    obs.resize(n * p.obs_frames * p.grid.num_cells());
    state.resize(n * p.state_dim());
    reward.resize(n);
    terminated.resize(n);
    truncated.resize(n);
    info.resize(n);
    min_dist.resize(n);
    BatchBuffers b;
    b.obs = obs.data();
    b.state = state.data();
    b.reward = reward.data();
    b.terminated = terminated.data();
    b.truncated = truncated.data();
    b.info = info.data();
    b.min_dist = min_dist.data();
    env.set_buffers(b, GridDtype::kUint8);
  }
};

}  // namespace pas::test_support
