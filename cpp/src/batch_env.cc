#include "pas/batch_env.h"

#include <algorithm>
#include <cstring>
#include <exception>
#include <stdexcept>
#include <string>

namespace pas {
namespace {

// float16 bit patterns of the three cell values 0, 0.5, 1.
constexpr std::uint16_t kHalfOfCode[3] = {0x0000, 0x3800, 0x3C00};

void convert(const std::uint8_t* codes, std::size_t n, GridDtype dtype, void* out) {
  if (dtype == GridDtype::kUint8) {
    std::memcpy(out, codes, n);
  } else {
    auto* o = static_cast<std::uint16_t*>(out);
    for (std::size_t k = 0; k < n; ++k) o[k] = kHalfOfCode[codes[k]];
  }
}

}  // namespace

BatchEnv::BatchEnv(int num_envs, const EnvParams& params, std::uint64_t seed_base,
                   int num_threads)
    : params_(params), num_threads_(num_threads) {
  if (num_envs < 1 || num_envs > 65536)
    throw std::invalid_argument("num_envs must be in [1, 65536], got " + std::to_string(num_envs));
  if (num_threads < 1 || num_threads > 256)
    throw std::invalid_argument("num_threads must be in [1, 256], got " +
                                std::to_string(num_threads));
  params_.validate();
  envs_.reserve(num_envs);
  for (int i = 0; i < num_envs; ++i) envs_.emplace_back(params_);
  next_seed_.resize(num_envs);
  pending_reset_.assign(num_envs, 0);
  seed_stride_ = static_cast<std::uint64_t>(num_envs);
  num_threads_ = std::min(num_threads_, num_envs);
  for (int w = 1; w < num_threads_; ++w) workers_.emplace_back([this, w] { worker_loop(w); });
  try {
    reset(seed_base);
  } catch (...) {
    // The destructor does not run for a throwing constructor: join the workers here, or the
    // joinable std::threads would call std::terminate.
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    work_cv_.notify_all();
    for (auto& t : workers_) t.join();
    throw;
  }
}

BatchEnv::~BatchEnv() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  work_cv_.notify_all();
  for (auto& t : workers_) t.join();
}

void BatchEnv::worker_loop(int worker) {
  std::uint64_t seen = 0;
  for (;;) {
    const std::function<void(int, int)>* task;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      work_cv_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      task = task_;
    }
    const int n = num_envs();
    (*task)(n * worker / num_threads_, n * (worker + 1) / num_threads_);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (--pending_ == 0) done_cv_.notify_one();
    }
  }
}

void BatchEnv::parallel_for(const std::function<void(int, int)>& fn) {
  const int n = num_envs();
  if (num_threads_ <= 1) {
    fn(0, n);
    return;
  }
  // An exception escaping a worker thread would call std::terminate: every share, the caller's
  // included, is guarded, and the first exception is rethrown once all shares have finished.
  std::exception_ptr error;
  std::mutex error_mutex;
  const std::function<void(int, int)> guarded = [&](int begin, int end) {
    try {
      fn(begin, end);
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = std::current_exception();
    }
  };
  {
    std::lock_guard<std::mutex> lock(mutex_);
    task_ = &guarded;
    pending_ = num_threads_ - 1;
    ++generation_;
  }
  work_cv_.notify_all();
  guarded(0, n / num_threads_);
  std::unique_lock<std::mutex> lock(mutex_);
  done_cv_.wait(lock, [&] { return pending_ == 0; });
  if (error) std::rethrow_exception(error);
}

void BatchEnv::set_buffers(const BatchBuffers& buffers, GridDtype dtype) {
  for (const BufferSlot& slot : kBatchBuffers)
    if (slot.required && !slot.get(buffers))
      throw std::invalid_argument(std::string("buffer '") + slot.name + "' is required");
  buf_ = buffers;
  dtype_ = dtype;
  has_buffers_ = true;
  for (int i = 0; i < num_envs(); ++i) write_obs(i, buf_.obs, buf_.gt, buf_.state);
}

void BatchEnv::write_obs(int i, void* obs, void* gt, float* state) const {
  const CrowdEnv& e = envs_[i];
  const std::size_t cells = params_.grid.num_cells();
  const std::size_t elem = dtype_ == GridDtype::kUint8 ? 1 : 2;
  thread_local std::vector<std::uint8_t> scratch;
  if (obs) {
    const std::size_t n = cells * params_.obs_frames;
    auto* dst = static_cast<std::uint8_t*>(obs) + i * n * elem;
    if (dtype_ == GridDtype::kUint8) {
      e.copy_obs_stack(dst);
    } else {
      scratch.resize(n);
      e.copy_obs_stack(scratch.data());
      convert(scratch.data(), n, dtype_, dst);
    }
  }
  if (gt) {
    const std::size_t n = cells * params_.gt_frames;
    auto* dst = static_cast<std::uint8_t*>(gt) + i * n * elem;
    if (dtype_ == GridDtype::kUint8) {
      e.copy_gt_stack(dst);
    } else {
      scratch.resize(n);
      e.copy_gt_stack(scratch.data());
      convert(scratch.data(), n, dtype_, dst);
    }
  }
  if (state) e.robot_state(state + i * params_.state_dim());
}

void BatchEnv::reset(std::uint64_t seed_base) {
  const int n = num_envs();
  parallel_for([&](int b, int e) {
    for (int i = b; i < e; ++i) {
      envs_[i].reset(seed_base + static_cast<std::uint64_t>(i));
      pending_reset_[i] = 0;
      next_seed_[i] = seed_base + static_cast<std::uint64_t>(i) + seed_stride_;
      if (has_buffers_) write_obs(i, buf_.obs, buf_.gt, buf_.state);
    }
  });
  (void)n;
}

void BatchEnv::reset_env(int i, std::uint64_t seed) {
  if (i < 0 || i >= num_envs())
    throw std::out_of_range("env index must be in [0, " + std::to_string(num_envs()) + "), got " +
                            std::to_string(i));
  envs_[i].reset(seed);
  pending_reset_[i] = 0;
  next_seed_[i] = seed + seed_stride_;
  if (has_buffers_) write_obs(i, buf_.obs, buf_.gt, buf_.state);
}

void BatchEnv::step(const float* actions) {
  if (!has_buffers_) throw std::logic_error("set_buffers() must be called before step()");
  parallel_for([&](int b, int e) {
    for (int i = b; i < e; ++i) {
      CrowdEnv& env = envs_[i];
      if (pending_reset_[i]) {
        env.reset(next_seed_[i]);
        next_seed_[i] += seed_stride_;
        pending_reset_[i] = 0;
        buf_.reward[i] = 0.0f;
        buf_.terminated[i] = buf_.truncated[i] = 0;
        buf_.info[i] = kInfoNothing;
        buf_.min_dist[i] = 0.0f;
        if (buf_.swept) buf_.swept[i] = 0;
        if (buf_.wall_collision) buf_.wall_collision[i] = 0;
        write_obs(i, buf_.obs, buf_.gt, buf_.state);
        continue;
      }
      const StepResult r = env.step(actions[2 * i], actions[2 * i + 1]);
      buf_.reward[i] = r.reward;
      buf_.terminated[i] = r.terminated;
      buf_.truncated[i] = r.truncated;
      buf_.info[i] = r.code;
      buf_.min_dist[i] = r.min_dist;
      if (buf_.swept) buf_.swept[i] = r.swept_collision;
      if (buf_.wall_collision) buf_.wall_collision[i] = r.wall_collision;
      if (r.terminated || r.truncated) {
        const EpisodeStats& s = env.stats();
        if (buf_.episode_seed) buf_.episode_seed[i] = s.seed;
        if (buf_.episode_length) buf_.episode_length[i] = s.steps;
        if (buf_.episode_return) buf_.episode_return[i] = static_cast<float>(s.ret);
        if (buf_.episode_path_length)
          buf_.episode_path_length[i] = static_cast<float>(s.path_length);
        if (buf_.episode_discomfort_steps) buf_.episode_discomfort_steps[i] = s.discomfort_steps;
        if (buf_.episode_swept_collision) buf_.episode_swept_collision[i] = s.swept_collision;
        if (buf_.final_obs || buf_.final_gt || buf_.final_state)
          write_obs(i, buf_.final_obs, buf_.final_gt, buf_.final_state);
        if (autoreset_) {
          env.reset(next_seed_[i]);
          next_seed_[i] += seed_stride_;
        } else {
          pending_reset_[i] = 1;
        }
      }
      write_obs(i, buf_.obs, buf_.gt, buf_.state);
    }
  });
}

void BatchEnv::orca_actions(bool ground_truth, const RobotOrcaParams& orca, float* out) {
  orca.validate();
  parallel_for([&](int b, int e) {
    for (int i = b; i < e; ++i) {
      const Vec2 a = envs_[i].orca_action(ground_truth, orca);
      out[2 * i] = static_cast<float>(a.x());
      out[2 * i + 1] = static_cast<float>(a.y());
    }
  });
}

void BatchEnv::orca_shield(const float* actions, const RobotOrcaParams& orca, float* out) {
  orca.validate();
  parallel_for([&](int b, int e) {
    for (int i = b; i < e; ++i) {
      const Vec2 a = envs_[i].orca_shield(Vec2(actions[2 * i], actions[2 * i + 1]), orca);
      out[2 * i] = static_cast<float>(a.x());
      out[2 * i + 1] = static_cast<float>(a.y());
    }
  });
}

}  // namespace pas
