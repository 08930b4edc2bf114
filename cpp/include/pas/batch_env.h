// Many CrowdEnvs stepped by one call, writing into caller-owned buffers (numpy arrays on the
// Python side): no allocation per step, optional worker threads.
//
// Auto-reset: an env whose episode ends is reset at once with its next seed; the step's outputs
// then hold the first observation of the new episode, and the final observation, state and
// episode totals of the finished one go to the final_* / episode_* buffers (valid only where
// terminated or truncated is set). Env i plays the seeds seed_base + i + k * num_envs,
// k = 0, 1, ...
//
// With autoreset off (Gymnasium's next-step mode) an env whose episode ended keeps its final
// state, so the step's outputs are the final observation and its state can be read; the next
// step() resets it with its next seed instead of stepping, writing the first observation with
// reward 0 and no episode end.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <type_traits>
#include <vector>

#include "pas/crowd.h"

namespace pas {

enum class GridDtype : int { kUint8 = 0, kFloat16 = 1 };

// All pointers are C-contiguous arrays with num_envs rows. Grids: uint8 holds the codes of
// grid.h (value * 2), float16 holds the values 0, 0.5, 1. Optional buffers may be null.
struct BatchBuffers {
  void* obs = nullptr;                  // (N, obs_frames, H, W) grid dtype
  void* gt = nullptr;                   // (N, gt_frames, H, W) grid dtype
  float* state = nullptr;               // (N, state_dim)
  float* reward = nullptr;              // (N,)
  std::uint8_t* terminated = nullptr;   // (N,) 0/1
  std::uint8_t* truncated = nullptr;    // (N,) 0/1
  std::int32_t* info = nullptr;         // (N,) InfoCode
  float* min_dist = nullptr;            // (N,) [m]
  std::uint8_t* swept = nullptr;        // (N,) swept collision during the step
  void* final_obs = nullptr;            // optional (N, obs_frames, H, W)
  void* final_gt = nullptr;             // optional (N, gt_frames, H, W)
  float* final_state = nullptr;         // optional (N, state_dim)
  std::uint64_t* episode_seed = nullptr;       // optional (N,)
  std::int32_t* episode_length = nullptr;      // optional (N,) steps
  float* episode_return = nullptr;             // optional (N,)
  float* episode_path_length = nullptr;        // optional (N,) [m]
  std::int32_t* episode_discomfort_steps = nullptr;  // optional (N,)
  std::uint8_t* episode_swept_collision = nullptr;   // optional (N,)
  std::uint8_t* wall_collision = nullptr;  // optional (N,) the step's collision was with a wall
};

// The table of the buffers above, listed once: BatchEnv::set_buffers checks the required ones
// from it, the binding checks and registers numpy arrays with it, and pas.sim.envs.make_buffers
// allocates them from it (pas._core.BATCH_BUFFERS).
enum class BufferType : int { kGrid, kFloat32, kUint8, kInt32, kUint64 };  // kGrid: grid dtype
enum class BufferShape : int {
  kObsStack,  // (N, obs_frames, size, size)
  kGtStack,   // (N, gt_frames, size, size)
  kState,     // (N, state_dim)
  kPerEnv,    // (N,)
};

struct BufferSlot {
  const char* name;
  BufferType type;
  BufferShape shape;
  bool required;
  void (*assign)(BatchBuffers&, void*);   // stores data in the member, converted to its type
  const void* (*get)(const BatchBuffers&);
};

namespace detail {
template <auto Member>
void assign_buffer(BatchBuffers& b, void* data) {
  using Pointer = std::remove_reference_t<decltype(b.*Member)>;
  b.*Member = static_cast<Pointer>(data);
}
template <auto Member>
const void* buffer_of(const BatchBuffers& b) {
  return b.*Member;
}
template <auto Member>
constexpr BufferSlot slot(const char* name, BufferType type, BufferShape shape, bool required) {
  return {name, type, shape, required, &assign_buffer<Member>, &buffer_of<Member>};
}
}  // namespace detail

inline constexpr BufferSlot kBatchBuffers[] = {
    detail::slot<&BatchBuffers::obs>("obs", BufferType::kGrid, BufferShape::kObsStack, true),
    detail::slot<&BatchBuffers::gt>("gt", BufferType::kGrid, BufferShape::kGtStack, false),
    detail::slot<&BatchBuffers::state>("state", BufferType::kFloat32, BufferShape::kState, true),
    detail::slot<&BatchBuffers::reward>("reward", BufferType::kFloat32, BufferShape::kPerEnv,
                                        true),
    detail::slot<&BatchBuffers::terminated>("terminated", BufferType::kUint8,
                                            BufferShape::kPerEnv, true),
    detail::slot<&BatchBuffers::truncated>("truncated", BufferType::kUint8, BufferShape::kPerEnv,
                                           true),
    detail::slot<&BatchBuffers::info>("info", BufferType::kInt32, BufferShape::kPerEnv, true),
    detail::slot<&BatchBuffers::min_dist>("min_dist", BufferType::kFloat32, BufferShape::kPerEnv,
                                          true),
    detail::slot<&BatchBuffers::swept>("swept", BufferType::kUint8, BufferShape::kPerEnv, false),
    detail::slot<&BatchBuffers::final_obs>("final_obs", BufferType::kGrid,
                                           BufferShape::kObsStack, false),
    detail::slot<&BatchBuffers::final_gt>("final_gt", BufferType::kGrid, BufferShape::kGtStack,
                                          false),
    detail::slot<&BatchBuffers::final_state>("final_state", BufferType::kFloat32,
                                             BufferShape::kState, false),
    detail::slot<&BatchBuffers::episode_seed>("episode_seed", BufferType::kUint64,
                                              BufferShape::kPerEnv, false),
    detail::slot<&BatchBuffers::episode_length>("episode_length", BufferType::kInt32,
                                                BufferShape::kPerEnv, false),
    detail::slot<&BatchBuffers::episode_return>("episode_return", BufferType::kFloat32,
                                                BufferShape::kPerEnv, false),
    detail::slot<&BatchBuffers::episode_path_length>("episode_path_length", BufferType::kFloat32,
                                                     BufferShape::kPerEnv, false),
    detail::slot<&BatchBuffers::episode_discomfort_steps>(
        "episode_discomfort_steps", BufferType::kInt32, BufferShape::kPerEnv, false),
    detail::slot<&BatchBuffers::episode_swept_collision>(
        "episode_swept_collision", BufferType::kUint8, BufferShape::kPerEnv, false),
    detail::slot<&BatchBuffers::wall_collision>("wall_collision", BufferType::kUint8,
                                                BufferShape::kPerEnv, false),
};

class BatchEnv {
 public:
  // num_threads: 1 steps on the calling thread; n > 1 adds n - 1 workers.
  BatchEnv(int num_envs, const EnvParams& params, std::uint64_t seed_base, int num_threads = 1);
  ~BatchEnv();
  BatchEnv(const BatchEnv&) = delete;
  BatchEnv& operator=(const BatchEnv&) = delete;

  int num_envs() const { return static_cast<int>(envs_.size()); }
  int num_threads() const { return num_threads_; }
  const EnvParams& params() const { return params_; }

  void set_buffers(const BatchBuffers& buffers, GridDtype dtype);

  // Restarts the seed schedule at seed_base and resets every env; writes the observations.
  void reset(std::uint64_t seed_base);
  // Resets env i with an explicit seed (its later episodes continue the schedule from there).
  void reset_env(int i, std::uint64_t seed);

  // actions: (N, 2) float32, see CrowdEnv::step.
  void step(const float* actions);

  void set_autoreset(bool same_step) { autoreset_ = same_step; }
  bool autoreset() const { return autoreset_; }

  // ORCA robot actions for every env: (N, 2) into `out`.
  void orca_actions(bool ground_truth, const RobotOrcaParams& orca, float* out);
  // The obs-orca shield for every env: CrowdEnv::orca_shield of the (N, 2) actions into `out`.
  void orca_shield(const float* actions, const RobotOrcaParams& orca, float* out);

  CrowdEnv& env(int i) { return envs_.at(i); }
  const CrowdEnv& env(int i) const { return envs_.at(i); }

 private:
  void write_obs(int i, void* obs, void* gt, float* state) const;
  void parallel_for(const std::function<void(int, int)>& fn);  // fn(begin, end) over envs
  void worker_loop(int worker);

  EnvParams params_;
  std::vector<CrowdEnv> envs_;
  std::vector<std::uint64_t> next_seed_;
  std::vector<std::uint8_t> pending_reset_;  // next-step mode: reset before the next step
  bool autoreset_ = true;
  std::uint64_t seed_stride_;
  BatchBuffers buf_;
  GridDtype dtype_ = GridDtype::kUint8;
  bool has_buffers_ = false;

  int num_threads_;
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable work_cv_, done_cv_;
  const std::function<void(int, int)>* task_ = nullptr;
  std::uint64_t generation_ = 0;
  int pending_ = 0;
  bool stop_ = false;
};

}  // namespace pas
