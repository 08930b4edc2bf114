// A mix of the wall layouts (scenario.layout_mix, docs/walls.md): each episode draws its layout,
// at the given rate; an episode of a mix is the episode of its layout's own config with the same
// seed; the start-up checks cover every layout the mix can draw.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "pas/crowd.h"
#include "pas/layout.h"

using namespace pas;

namespace {

Polygon box(double x0, double y0, double x1, double y1) {
  return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
}

// The corridor and corner presets' ranges (configs/walls.yaml), with `layout` and `mix`.
EnvParams walls_params(Layout layout, double mix) {
  EnvParams p;
  ScenarioParams& s = p.scenario;
  s.layout = layout;
  s.layout_mix = mix;
  s.num_humans = 4;
  s.corridor_width = 3.0;
  s.corridor_width_max = 4.0;
  s.corridor_length = 12.0;
  s.corridor_length_max = 16.0;
  s.corner_arm_width = 3.0;
  s.corner_arm_width_max = 4.0;
  s.corner_arm_length = 5.0;
  s.corner_arm_length_max = 7.0;
  s.layout_angle_max = kTwoPi;
  s.layout_mirror = 0.5;
  return p;
}

std::string refusal(const EnvParams& p) {
  try {
    p.validate();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

std::vector<std::uint8_t> obs_stack(const CrowdEnv& e) {
  const EnvParams& p = e.params();
  std::vector<std::uint8_t> out(static_cast<std::size_t>(p.obs_frames) * p.grid.num_cells());
  e.copy_obs_stack(out.data());
  return out;
}

}  // namespace

TEST(LayoutMixTest, TheLayoutsThatCanBeDrawn) {
  EXPECT_EQ(walls_params(Layout::kCorridor, 0.0).scenario.drawn_layouts(),
            std::vector<Layout>{Layout::kCorridor});
  EXPECT_EQ(walls_params(Layout::kCorridor, 0.5).scenario.drawn_layouts(),
            (std::vector<Layout>{Layout::kCorridor, Layout::kCorner}));
  EXPECT_EQ(walls_params(Layout::kCorner, 1.0).scenario.drawn_layouts(),
            std::vector<Layout>{Layout::kCorridor});
  EXPECT_EQ(other_wall_layout(Layout::kCorner), Layout::kCorridor);
  EXPECT_EQ(other_wall_layout(Layout::kOpen), Layout::kOpen);
}

TEST(LayoutMixTest, EachEpisodeDrawsItsLayoutAtTheGivenRate) {
  CrowdEnv e(walls_params(Layout::kCorridor, 0.3));
  const int episodes = 2000;
  int corners = 0;
  for (std::uint64_t seed = 0; seed < episodes; ++seed) {
    e.reset(seed);
    const bool corner = e.layout() == Layout::kCorner;
    corners += corner;
    // The walls and the route are the drawn layout's: only the corner has a waypoint and
    // L-shaped (six-vertex) walls.
    ASSERT_EQ(e.waypoints().size(), corner ? 1u : 0u) << "seed " << seed;
    ASSERT_EQ(e.walls().polygons()[0].size(), corner ? 6u : 4u) << "seed " << seed;
  }
  // 0.3 of 2000 episodes: a standard error of 0.010.
  EXPECT_NEAR(static_cast<double>(corners) / episodes, 0.3, 0.04) << corners;
}

TEST(LayoutMixTest, AnEpisodeOfAMixIsTheEpisodeOfItsLayoutsOwnConfig) {
  CrowdEnv mixed(walls_params(Layout::kCorridor, 0.5));
  CrowdEnv corridor(walls_params(Layout::kCorridor, 0.0));
  CrowdEnv corner(walls_params(Layout::kCorner, 0.0));
  CrowdEnv all_corner(walls_params(Layout::kCorridor, 1.0));  // every episode the other one
  int drawn[3] = {0, 0, 0};
  for (std::uint64_t seed = 0; seed < 40; ++seed) {
    mixed.reset(seed);
    all_corner.reset(seed);
    ASSERT_EQ(all_corner.layout(), Layout::kCorner);
    CrowdEnv& same = mixed.layout() == Layout::kCorner ? corner : corridor;
    same.reset(seed);
    ++drawn[static_cast<int>(mixed.layout())];
    ASSERT_EQ(mixed.walls().polygons(), same.walls().polygons()) << "seed " << seed;
    ASSERT_EQ(mixed.waypoints(), same.waypoints()) << "seed " << seed;
    for (int t = 0; t < 20; ++t) {
      const double a0 = std::sin(0.3 * t + seed), a1 = std::cos(0.2 * t);
      const StepResult rm = mixed.step(a0, a1), rs = same.step(a0, a1);
      ASSERT_EQ(rm.reward, rs.reward) << "seed " << seed << " t " << t;
      ASSERT_EQ(rm.code, rs.code) << "seed " << seed << " t " << t;
      ASSERT_EQ(mixed.robot_position(), same.robot_position()) << "seed " << seed;
      for (int h = 0; h < same.num_humans(); ++h)
        ASSERT_EQ(mixed.humans()[h].center, same.humans()[h].center) << "seed " << seed;
      ASSERT_EQ(obs_stack(mixed), obs_stack(same)) << "seed " << seed << " t " << t;
      if (rm.terminated || rm.truncated) break;
    }
  }
  EXPECT_GT(drawn[1], 5);
  EXPECT_GT(drawn[2], 5);
}

TEST(LayoutMixTest, TheChecksCoverEveryLayoutOfTheMix) {
  // A corner too narrow for the robot and a person side by side: only a mix draws it.
  EnvParams narrow = walls_params(Layout::kCorridor, 0.0);
  narrow.scenario.corner_arm_width = 1.0;
  narrow.scenario.corner_arm_width_max = -1.0;
  EXPECT_EQ(refusal(narrow), "");
  narrow.scenario.layout_mix = 0.5;
  EXPECT_NE(refusal(narrow).find("scenario.corner_arm_width must be > 2"), std::string::npos)
      << refusal(narrow);
  // A wall across the corner's -x arm between the robot's start and the junction leaves the
  // corridor a 1 m gap by its lower wall: playable there, not in the corner.
  EnvParams cut = walls_params(Layout::kCorridor, 0.0);
  cut.scenario.obstacles = {box(-1.0, -0.5, -0.8, 4.5)};
  EXPECT_EQ(refusal(cut), "");
  cut.scenario.layout_mix = 0.5;
  EXPECT_NE(refusal(cut).find("scenario.obstacles[0] of layout 'corner': the robot's start area "
                              "is cut off"), std::string::npos) << refusal(cut);
  // A polygon's own faults name the mix.
  cut.scenario.obstacles = {{{0, 0}, {0, 1}, {1, 1}}};
  EXPECT_NE(refusal(cut).find("scenario.obstacles[0] of layouts 'corridor' and 'corner': the "
                              "vertices run clockwise"), std::string::npos) << refusal(cut);
  // The open circle crossing has no other layout; a probability is in [0, 1].
  EnvParams open;
  open.scenario.layout_mix = 0.5;
  EXPECT_NE(refusal(open).find("scenario.layout_mix must be 0 with layout 'open'"),
            std::string::npos) << refusal(open);
  EnvParams over = walls_params(Layout::kCorner, 1.5);
  EXPECT_NE(refusal(over).find("scenario.layout_mix"), std::string::npos) << refusal(over);
}
