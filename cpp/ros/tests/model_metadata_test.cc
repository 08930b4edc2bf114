// The policy file's geometry: the stored zip member is found and its JSON read; damaged,
// compressed or incomplete files are refused with a reason. (tests/test_deploy_geometry.py reads
// real files written by pas.export through pas_driver.)
#include "pas_ros/model_metadata.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

void put16(std::string& b, std::uint16_t v) {
  b += static_cast<char>(v & 0xff);
  b += static_cast<char>(v >> 8);
}
void put32(std::string& b, std::uint32_t v) {
  put16(b, static_cast<std::uint16_t>(v & 0xffff));
  put16(b, static_cast<std::uint16_t>(v >> 16));
}

struct Member {
  std::string name, data;
  std::uint16_t method = 0;
};

// A zip like torch.jit.save's: local headers + data, central directory, end record.
std::string make_zip(const std::vector<Member>& members) {
  std::string b, cd;
  for (const Member& m : members) {
    const std::uint32_t off = static_cast<std::uint32_t>(b.size());
    put32(b, 0x04034b50u);
    put16(b, 20); put16(b, 0); put16(b, m.method); put16(b, 0); put16(b, 0);
    put32(b, 0); put32(b, m.data.size()); put32(b, m.data.size());
    put16(b, m.name.size()); put16(b, 0);
    b += m.name + m.data;
    put32(cd, 0x02014b50u);
    put16(cd, 20); put16(cd, 20); put16(cd, 0); put16(cd, m.method); put16(cd, 0); put16(cd, 0);
    put32(cd, 0); put32(cd, m.data.size()); put32(cd, m.data.size());
    put16(cd, m.name.size()); put16(cd, 0); put16(cd, 0); put16(cd, 0); put16(cd, 0);
    put32(cd, 0); put32(cd, off);
    cd += m.name;
  }
  const std::uint32_t cd_off = static_cast<std::uint32_t>(b.size());
  b += cd;
  put32(b, 0x06054b50u);
  put16(b, 0); put16(b, 0); put16(b, members.size()); put16(b, members.size());
  put32(b, cd.size()); put32(b, cd_off); put16(b, 0);
  return b;
}

const char* kMeta = R"({
 "format": "pas-policy", "format_version": 1, "method": "obs-fe", "kinematics": "holonomic",
 "grid": {"frames": 4, "rows": 50, "cols": 50, "resolution": 0.2, "fov_radius": 3.0,
          "heading_aligned": false, "dtype": "uint8", "codes": "0 free, \"1\" unknown\n"},
 "state": {"layout": ["x - goal_x [m]", "y"], "dim": 4},
 "limits": {"time_step": 0.25, "robot_max_speed": 2.0},
 "laser": {"num_beams": 720, "fov": 6.283185307179586, "range_min": 0.0, "range_max": 25.0},
 "parity": {"max_abs_diff": 0.0, "nan": NaN}, "source_checkpoint": null
})";

// `m` with `what` replaced by `with` must be refused with a message containing `why`.
void refused(std::string m, const std::string& what, const std::string& with,
             const std::string& why) {
  m.replace(m.find(what), what.size(), with);
  try {
    pas_ros::parse_model_geometry(m);
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
    return;
  }
  ADD_FAILURE() << "accepted; expected: " << why;
}

}  // namespace

TEST(ModelMetadata, ReadsTheStoredMemberAndTheGeometry) {
  const std::string zip = make_zip({{"archive/extra/metadata.json", kMeta},
                                    {"archive/data.pkl", "xyz"}});
  const std::string json = pas_ros::zip_stored_member(zip, "/extra/metadata.json");
  EXPECT_EQ(json, kMeta);
  const pas_ros::ModelGeometry g = pas_ros::parse_model_geometry(json);
  EXPECT_EQ(g.method, "obs-fe");
  EXPECT_EQ(g.kinematics, "holonomic");
  EXPECT_EQ(g.frames, 4);
  EXPECT_EQ(g.rows, 50);
  EXPECT_EQ(g.cols, 50);
  EXPECT_DOUBLE_EQ(g.resolution, 0.2);
  EXPECT_DOUBLE_EQ(g.fov_radius, 3.0);
  EXPECT_FALSE(g.heading_aligned);
  EXPECT_DOUBLE_EQ(g.time_step, 0.25);
  EXPECT_EQ(g.num_beams, 720);
  EXPECT_DOUBLE_EQ(g.range_max, 25.0);
}

TEST(ModelMetadata, RefusesDamagedCompressedAndIncompleteFiles) {
  auto refused = [](const std::string& zip, const std::string& why) {
    try {
      pas_ros::parse_model_geometry(pas_ros::zip_stored_member(zip, "/extra/metadata.json"));
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
      return;
    }
    ADD_FAILURE() << "accepted; expected: " << why;
  };
  const std::string good = make_zip({{"archive/extra/metadata.json", kMeta}});
  refused("", "not a zip");
  refused(std::string(100, 'x'), "no end of central directory");
  refused(good.substr(0, good.size() - 30), "no end of central directory");
  refused(make_zip({{"archive/data.pkl", "x"}}), "no /extra/metadata.json");
  refused(make_zip({{"archive/extra/metadata.json", kMeta, 8}}), "compressed");
  std::string no_rows = kMeta;
  no_rows.replace(no_rows.find("\"rows\": 50,"), 11, "");
  refused(make_zip({{"archive/extra/metadata.json", no_rows}}), "no grid.rows");
  std::string half = kMeta;
  refused(make_zip({{"archive/extra/metadata.json", half.substr(0, 200)}}), "metadata.json");
  std::string res = kMeta;
  res.replace(res.find("0.2,"), 3, "\"x\"");
  refused(make_zip({{"archive/extra/metadata.json", res}}), "grid.resolution is not");
  EXPECT_THROW(pas_ros::read_model_geometry("/nonexistent/policy.ts"), std::runtime_error);
}

TEST(ModelMetadata, APriorPolicyBringsItsObsOrcaValues) {
  std::string meta = kMeta;
  EXPECT_TRUE(pas_ros::parse_model_geometry(meta).prior.empty());
  const std::string prior = R"( "prior": "obs-orca", "config": {
   "robot_orca": {"neighbor_dist": 8.0, "max_neighbors": 7, "time_horizon": 4.0,
                  "time_horizon_obst": 3.0, "safety_space": 0.05, "pref_speed": 1.25},
   "env": {"scenario": {"robot_radius": 0.25, "orca_radius_pad": 0.02, "robot_max_speed": 1.5}}},)";
  meta.insert(meta.find("\"format\""), prior);
  const pas_ros::ModelGeometry g = pas_ros::parse_model_geometry(meta);
  EXPECT_EQ(g.prior, "obs-orca");
  EXPECT_EQ(g.robot_orca.neighbor_dist, 8.0);
  EXPECT_EQ(g.robot_orca.max_neighbors, 7);
  EXPECT_EQ(g.robot_orca.time_horizon, 4.0);
  EXPECT_EQ(g.robot_orca.time_horizon_obst, 3.0);
  EXPECT_EQ(g.robot_orca.safety_space, 0.05);
  EXPECT_EQ(g.robot_orca.pref_speed, 1.25);
  // Without robot_orca.responsibility (exported before it existed): RVO2's half share.
  EXPECT_EQ(g.robot_orca.responsibility, 0.5);
  EXPECT_EQ(g.robot_radius, 0.25);
  EXPECT_EQ(g.orca_radius_pad, 0.02);
  EXPECT_EQ(g.robot_max_speed, 1.5);
  refused(meta, "\"obs-orca\"", "\"gt-orca\"", "computes obs-orca's action only");
  refused(meta, "\"pref_speed\": 1.25", "\"pref\": 1.25", "no config.robot_orca.pref_speed");
  refused(meta, "\"max_neighbors\": 7", "\"max_neighbors\": 7.5", "is not an integer");
  refused(meta, "\"orca_radius_pad\": 0.02,", "", "no config.env.scenario.orca_radius_pad");
  // Without config.env.tracker (exported before it existed): the paper's tracker.
  EXPECT_EQ(g.tracker.alpha, 1.0);
  EXPECT_EQ(g.tracker.max_gap, 1);
  const std::string scenario = R"("env": {"scenario")";
  std::string tracked = meta;
  tracked.replace(tracked.find(scenario), scenario.size(),
                  R"("env": {"tracker": {"alpha": 0.5, "max_gap": 4}, "scenario")");
  const pas_ros::ModelGeometry t = pas_ros::parse_model_geometry(tracked);
  EXPECT_EQ(t.tracker.alpha, 0.5);
  EXPECT_EQ(t.tracker.max_gap, 4);
  refused(tracked, "\"alpha\": 0.5", "\"alpha\": 0", "config.env.tracker.alpha");
  refused(tracked, "\"max_gap\": 4", "\"max_gap\": 2.5", "is not an integer");
  refused(tracked, "\"max_gap\": 4", "\"gap\": 4", "no config.env.tracker.max_gap");
}

TEST(ModelMetadata, AShieldedPolicyBringsItsObsOrcaValuesAndItsAccelerationLimit) {
  std::string meta = kMeta;
  EXPECT_TRUE(pas_ros::parse_model_geometry(meta).shield.empty());
  const std::string shield = R"( "shield": "obs-orca", "config": {
   "robot_orca": {"neighbor_dist": 8.0, "max_neighbors": 7, "time_horizon": 4.0,
                  "time_horizon_obst": 3.0, "safety_space": 0.05, "pref_speed": 1.25,
                  "responsibility": 1.0},
   "env": {"scenario": {"robot_radius": 0.25, "orca_radius_pad": 0.02, "robot_max_speed": 1.5}}},)";
  meta.insert(meta.find("\"format\""), shield);
  refused(meta, "\"robot_max_speed\": 2.0}", "\"robot_max_speed\": 2.0}",
          "no limits.robot_max_accel");
  meta.replace(meta.find("\"robot_max_speed\": 2.0}"), 23,
               "\"robot_max_speed\": 2.0, \"robot_max_accel\": 1.5}");
  const pas_ros::ModelGeometry g = pas_ros::parse_model_geometry(meta);
  EXPECT_EQ(g.shield, "obs-orca");
  EXPECT_TRUE(g.prior.empty());
  EXPECT_EQ(g.robot_max_accel, 1.5);
  EXPECT_EQ(g.robot_orca.pref_speed, 1.25);
  EXPECT_EQ(g.robot_orca.responsibility, 1.0);
  EXPECT_EQ(g.robot_max_speed, 1.5);
  refused(meta, "\"responsibility\": 1.0", "\"responsibility\": \"all\"",
          "config.robot_orca.responsibility");
  refused(meta, "\"shield\": \"obs-orca\"", "\"shield\": \"gt-orca\"", "the obs-orca shield only");
  refused(meta, "\"kinematics\": \"holonomic\"", "\"kinematics\": \"unicycle\"",
          "takes a holonomic velocity");
}
