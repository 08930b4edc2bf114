// Guarded LCM decoding: round trips, hostile lengths (no allocation), truncation, trailing
// bytes, wrong types, NaN, and a mutation fuzz that must never throw or crash.
#include "pas_ros/lcm_guard.h"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

using pas_ros::DecodeError;

namespace {

pas_lcm::observation_t make_obs(int frames, int rows) {
  pas_lcm::observation_t o{};
  o.utime = 1;
  o.seq = 1;
  o.schema_version = pas_ros::kSchemaVersion;
  o.kinematics = 1;
  o.time_step = 0.25;
  o.resolution = 0.1;
  o.num_frames = frames;
  o.rows = o.cols = rows;
  o.num_cells = frames * rows * rows;
  o.grid.assign(o.num_cells, 1);
  return o;
}

pas_lcm::velocity_cmd_t make_cmd() {
  pas_lcm::velocity_cmd_t c{};
  c.utime = 1;
  c.seq = 2;
  c.schema_version = pas_ros::kSchemaVersion;
  c.kinematics = 1;
  c.v = 0.3;
  c.omega = -0.2;
  c.obs_seq = 1;
  c.obs_utime = 1;
  return c;
}

template <typename T>
std::vector<std::uint8_t> encode(const T& m) {
  std::vector<std::uint8_t> b(m.getEncodedSize());
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

}  // namespace

TEST(LcmGuard, RoundTrips) {
  auto b = encode(make_obs(4, 100));
  pas_lcm::observation_t o;
  ASSERT_EQ(pas_ros::decode_observation(b.data(), b.size(), &o), DecodeError::kOk);
  EXPECT_EQ(o.num_cells, 40000);
  auto c = encode(make_cmd());
  pas_lcm::velocity_cmd_t m;
  ASSERT_EQ(pas_ros::decode_velocity_cmd(c.data(), c.size(), &m), DecodeError::kOk);
  EXPECT_EQ(m.v, 0.3);
}

TEST(LcmGuard, HugeAndNegativeLengthsRejectedBeforeAllocation) {
  auto b = encode(make_obs(1, 8));
  const std::size_t header = b.size() - 64;
  for (std::int32_t n : {std::numeric_limits<std::int32_t>::max(), -1, 65})
  {
    auto h = b;
    h[header - 4] = static_cast<std::uint8_t>(n >> 24);
    h[header - 3] = static_cast<std::uint8_t>(n >> 16);
    h[header - 2] = static_cast<std::uint8_t>(n >> 8);
    h[header - 1] = static_cast<std::uint8_t>(n);
    pas_lcm::observation_t o;
    const DecodeError e = pas_ros::decode_observation(h.data(), h.size(), &o);
    EXPECT_TRUE(e == DecodeError::kBadLength || e == DecodeError::kBadSize) << n;
    EXPECT_LT(o.grid.capacity(), 1000u) << "allocated for n = " << n;
  }
}

TEST(LcmGuard, TruncatedTrailingWrongType) {
  auto c = encode(make_cmd());
  pas_lcm::velocity_cmd_t m;
  for (std::size_t cut : {0ul, 7ul, 8ul, c.size() - 1})
    EXPECT_NE(pas_ros::decode_velocity_cmd(c.data(), cut, &m), DecodeError::kOk);
  auto longer = c;
  longer.push_back(0);
  EXPECT_EQ(pas_ros::decode_velocity_cmd(longer.data(), longer.size(), &m), DecodeError::kBadSize);
  auto o = encode(make_obs(1, 8));
  EXPECT_EQ(pas_ros::decode_velocity_cmd(o.data(), o.size(), &m), DecodeError::kWrongType);
  EXPECT_EQ(pas_ros::decode_velocity_cmd(nullptr, 0, &m), DecodeError::kTruncated);
}

TEST(LcmGuard, MeaningChecked) {
  pas_lcm::velocity_cmd_t m;
  auto bad = make_cmd();
  bad.v = std::numeric_limits<double>::quiet_NaN();
  auto b = encode(bad);
  EXPECT_EQ(pas_ros::decode_velocity_cmd(b.data(), b.size(), &m), DecodeError::kNonFinite);
  bad = make_cmd();
  bad.schema_version = 9;
  b = encode(bad);
  EXPECT_EQ(pas_ros::decode_velocity_cmd(b.data(), b.size(), &m), DecodeError::kSchema);
  bad = make_cmd();
  bad.kinematics = 3;
  b = encode(bad);
  EXPECT_EQ(pas_ros::decode_velocity_cmd(b.data(), b.size(), &m), DecodeError::kOutOfRange);
  auto ob = make_obs(1, 8);
  ob.grid[5] = 9;
  b = encode(ob);
  pas_lcm::observation_t o;
  EXPECT_EQ(pas_ros::decode_observation(b.data(), b.size(), &o), DecodeError::kOutOfRange);
  ob = make_obs(1, 8);
  ob.obs_orca_action[1] = std::numeric_limits<double>::infinity();
  b = encode(ob);
  EXPECT_EQ(pas_ros::decode_observation(b.data(), b.size(), &o), DecodeError::kNonFinite);
  ob.obs_orca_action[1] = -1e3;
  b = encode(ob);
  EXPECT_EQ(pas_ros::decode_observation(b.data(), b.size(), &o), DecodeError::kOutOfRange);
}

TEST(LcmGuard, AnObservationOfSchemaVersion1IsNamedAsSuch) {
  // Version 1's observation_t had no obs_orca_action: its fingerprint, then its fields.
  auto b = encode(make_obs(1, 8));
  for (int i = 0; i < 8; ++i)
    b[i] = static_cast<std::uint8_t>(static_cast<std::uint64_t>(pas_ros::kObservationV1Hash) >>
                                     (56 - 8 * i));
  b.erase(b.begin() + 8 + 8 + 8 + 4 + 8 + 1 + 9 * 8, b.begin() + 8 + 8 + 8 + 4 + 8 + 1 + 11 * 8);
  pas_lcm::observation_t o;
  EXPECT_EQ(pas_ros::decode_observation(b.data(), b.size(), &o), DecodeError::kSchema);
  EXPECT_STREQ(pas_ros::decode_error_name(DecodeError::kSchema), "schema_version");
}

TEST(LcmGuard, MutationFuzzNeverThrows) {
  std::mt19937 rng(0);
  const std::vector<std::vector<std::uint8_t>> seeds = {encode(make_obs(1, 8)), encode(make_cmd())};
  int ok = 0;
  for (int i = 0; i < 200000; ++i) {
    auto b = seeds[i % 2];
    const int flips = 1 + rng() % 4;
    for (int k = 0; k < flips; ++k) b[rng() % b.size()] = static_cast<std::uint8_t>(rng());
    if (rng() % 4 == 0) b.resize(rng() % (b.size() + 8));
    pas_lcm::observation_t o;
    pas_lcm::velocity_cmd_t c;
    pas_lcm::heartbeat_t h;
    EXPECT_NO_THROW({
      ok += pas_ros::decode_observation(b.data(), b.size(), &o) == DecodeError::kOk;
      ok += pas_ros::decode_velocity_cmd(b.data(), b.size(), &c) == DecodeError::kOk;
      ok += pas_ros::decode_heartbeat(b.data(), b.size(), &h) == DecodeError::kOk;
    });
    if (pas_ros::decode_velocity_cmd(b.data(), b.size(), &c) == DecodeError::kOk)
      ASSERT_TRUE(std::isfinite(c.v) && std::isfinite(c.omega) && std::isfinite(c.vx));
  }
  EXPECT_LT(ok, 200000);
}
