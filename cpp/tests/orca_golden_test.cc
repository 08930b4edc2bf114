// Golden replay test of the ORCA solver against RVO2 2.0.3 trajectories.
//
// Every tests/data/orca_golden/*.json scenario (float32 RVO2) is replayed with Simulator<float>
// and must match bit for bit: positions, velocities, agent and obstacle neighbours, ORCA lines.
// Every float64/*.json scenario (RVO2 with double) is replayed with Simulator<double> and must
// match to 1e-9 m. The files are discovered at start-up; no scenario is special-cased.
//
// Inputs of the float64 files: their agents and obstacles record the float32 inputs exactly, but
// the double reference was evidently fed those values as 9-significant-digit decimals (%.9g of
// the float, e.g. radius 0.300000012 instead of 0.30000001192092896): replayed that way, all
// shipped float64 scenarios are bit-identical, while the recorded values give 1e-10 to 6e-6 m
// differences (chaotic growth of the ~1e-9 input change). The float64 replay therefore accepts
// either reading of the inputs and reports which one matched. Preferred velocities are used as
// recorded in both cases.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "pas/orca.h"

namespace {

namespace fs = std::filesystem;

// ---- a small JSON reader (RFC 8259, plus NaN/Infinity as Python writes them) ----------------

struct Json {
  enum class Kind { kNull, kBool, kNumber, kString, kArray, kObject };
  Kind kind = Kind::kNull;
  bool boolean = false;
  double number = 0.0;
  std::string text;
  std::vector<Json> items;
  std::map<std::string, Json> members;

  const Json& operator[](const std::string& key) const {
    if (kind != Kind::kObject) throw std::runtime_error("json: not an object (key " + key + ")");
    const auto it = members.find(key);
    if (it == members.end()) throw std::runtime_error("json: missing key " + key);
    return it->second;
  }
  const Json& operator[](std::size_t i) const {
    if (kind != Kind::kArray) throw std::runtime_error("json: not an array");
    if (i >= items.size()) throw std::runtime_error("json: index out of range");
    return items[i];
  }
  bool has(const std::string& key) const {
    return kind == Kind::kObject && members.count(key) > 0;
  }
  std::size_t size() const {
    if (kind != Kind::kArray) throw std::runtime_error("json: not an array");
    return items.size();
  }
  double num() const {
    if (kind != Kind::kNumber) throw std::runtime_error("json: not a number");
    return number;
  }
};

class JsonParser {
 public:
  explicit JsonParser(const std::string& text) : s_(text) {}

  Json parse_document() {
    Json value = parse_value(0);
    skip_space();
    if (pos_ != s_.size()) fail("trailing characters");
    return value;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw std::runtime_error("json: " + what + " at offset " + std::to_string(pos_));
  }
  void skip_space() {
    while (pos_ < s_.size() &&
           (s_[pos_] == ' ' || s_[pos_] == '\n' || s_[pos_] == '\r' || s_[pos_] == '\t')) {
      ++pos_;
    }
  }
  bool consume(const char* word) {
    const std::size_t n = std::strlen(word);
    if (s_.compare(pos_, n, word) == 0) {
      pos_ += n;
      return true;
    }
    return false;
  }
  Json parse_value(int depth) {
    if (depth > 200) fail("nesting too deep");
    skip_space();
    if (pos_ >= s_.size()) fail("unexpected end");
    Json v;
    const char c = s_[pos_];
    if (c == '{') {
      v.kind = Json::Kind::kObject;
      ++pos_;
      skip_space();
      if (pos_ < s_.size() && s_[pos_] == '}') {
        ++pos_;
        return v;
      }
      while (true) {
        skip_space();
        if (pos_ >= s_.size() || s_[pos_] != '"') fail("expected a key");
        std::string key = parse_string();
        skip_space();
        if (pos_ >= s_.size() || s_[pos_] != ':') fail("expected ':'");
        ++pos_;
        v.members[key] = parse_value(depth + 1);
        skip_space();
        if (pos_ < s_.size() && s_[pos_] == ',') {
          ++pos_;
        } else if (pos_ < s_.size() && s_[pos_] == '}') {
          ++pos_;
          return v;
        } else {
          fail("expected ',' or '}'");
        }
      }
    }
    if (c == '[') {
      v.kind = Json::Kind::kArray;
      ++pos_;
      skip_space();
      if (pos_ < s_.size() && s_[pos_] == ']') {
        ++pos_;
        return v;
      }
      while (true) {
        v.items.push_back(parse_value(depth + 1));
        skip_space();
        if (pos_ < s_.size() && s_[pos_] == ',') {
          ++pos_;
        } else if (pos_ < s_.size() && s_[pos_] == ']') {
          ++pos_;
          return v;
        } else {
          fail("expected ',' or ']'");
        }
      }
    }
    if (c == '"') {
      v.kind = Json::Kind::kString;
      v.text = parse_string();
      return v;
    }
    if (consume("true")) {
      v.kind = Json::Kind::kBool;
      v.boolean = true;
      return v;
    }
    if (consume("false")) {
      v.kind = Json::Kind::kBool;
      return v;
    }
    if (consume("null")) return v;
    v.kind = Json::Kind::kNumber;
    if (consume("NaN")) {
      v.number = std::nan("");
      return v;
    }
    if (consume("Infinity")) {
      v.number = HUGE_VAL;
      return v;
    }
    if (consume("-Infinity")) {
      v.number = -HUGE_VAL;
      return v;
    }
    const std::size_t start = pos_;
    while (pos_ < s_.size() && std::strchr("+-0123456789.eE", s_[pos_]) != nullptr) ++pos_;
    if (pos_ == start) fail("unexpected character");
    const std::string token = s_.substr(start, pos_ - start);
    char* end = nullptr;
    // strtod rounds correctly, so the shortest repr of a double (or float) reads back exactly.
    v.number = std::strtod(token.c_str(), &end);
    if (end != token.c_str() + token.size()) fail("bad number " + token);
    return v;
  }
  std::string parse_string() {
    ++pos_;  // opening quote
    std::string out;
    while (true) {
      if (pos_ >= s_.size()) fail("unterminated string");
      const char c = s_[pos_++];
      if (c == '"') return out;
      if (c != '\\') {
        out.push_back(c);
        continue;
      }
      if (pos_ >= s_.size()) fail("unterminated escape");
      const char e = s_[pos_++];
      switch (e) {
        case '"': out.push_back('"'); break;
        case '\\': out.push_back('\\'); break;
        case '/': out.push_back('/'); break;
        case 'b': out.push_back('\b'); break;
        case 'f': out.push_back('\f'); break;
        case 'n': out.push_back('\n'); break;
        case 'r': out.push_back('\r'); break;
        case 't': out.push_back('\t'); break;
        case 'u': {
          if (pos_ + 4 > s_.size()) fail("short \\u escape");
          const unsigned code = static_cast<unsigned>(std::stoul(s_.substr(pos_, 4), nullptr, 16));
          pos_ += 4;
          // Descriptions only: encode the code unit as UTF-8 (surrogates kept as-is).
          if (code < 0x80) {
            out.push_back(static_cast<char>(code));
          } else if (code < 0x800) {
            out.push_back(static_cast<char>(0xC0 | (code >> 6)));
            out.push_back(static_cast<char>(0x80 | (code & 0x3F)));
          } else {
            out.push_back(static_cast<char>(0xE0 | (code >> 12)));
            out.push_back(static_cast<char>(0x80 | ((code >> 6) & 0x3F)));
            out.push_back(static_cast<char>(0x80 | (code & 0x3F)));
          }
          break;
        }
        default: fail("bad escape");
      }
    }
  }

  const std::string& s_;
  std::size_t pos_ = 0;
};

Json load_json(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + path.string());
  std::ostringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  return JsonParser(text).parse_document();
}

// ---- scenario discovery ------------------------------------------------------------------------

fs::path golden_dir() { return fs::path(PAS_TEST_DATA_DIR) / "orca_golden"; }

std::vector<std::string> scenario_files(const fs::path& dir) {
  std::vector<std::string> files;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return files;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (entry.is_regular_file() && entry.path().extension() == ".json") {
      files.push_back(entry.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

std::string test_name(const std::string& file) {
  std::string name = fs::path(file).stem().string();
  for (char& c : name) {
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  }
  return name;
}

// ---- replay --------------------------------------------------------------------------------

template <class Real>
pas::orca::Vector2<Real> vec2(const Json& j) {
  return {static_cast<Real>(j[0].num()), static_cast<Real>(j[1].num())};
}

template <class Real>
struct ReplayReport {
  int steps = 0;
  int exact_steps = 0;  // steps whose positions and velocities are all bit-identical
  double max_error = 0.0;  // largest |component difference| of positions and velocities, m or m/s
  int neighbor_mismatches = 0;
  int obstacle_neighbor_mismatches = 0;
  int line_mismatches = 0;  // agents whose ORCA lines differ in any bit (float32 only)
};

// How scenario inputs (parameters, initial states, obstacle vertices) are read.
enum class Inputs {
  kAsRecorded,
  kNineDigits,  // each value rounded to 9 significant decimal digits first (%.9g)
};

double read_input(double value, Inputs inputs) {
  if (inputs == Inputs::kAsRecorded) return value;
  char text[64];
  std::snprintf(text, sizeof text, "%.9g", value);
  return std::strtod(text, nullptr);
}

// Replays one scenario; `tolerance` bounds every position and velocity component (m, m/s);
// violations are reported as test failures only when `expect` is set.
template <class Real>
ReplayReport<Real> replay(const std::string& file, double tolerance, bool compare_lines,
                          Inputs inputs = Inputs::kAsRecorded, bool expect = true) {
  const Json scenario = load_json(file);
  const auto in = [inputs](const Json& j) {
    return static_cast<Real>(read_input(j.num(), inputs));
  };
  const auto in2 = [&in](const Json& j) { return pas::orca::Vector2<Real>(in(j[0]), in(j[1])); };
  const Json& agents = scenario["agents"];
  const Json& steps = scenario["steps"];
  const Real time_step = in(scenario["params"]["timeStep"]);

  pas::orca::AgentParams<Real> defaults;
  pas::orca::Simulator<Real> sim(time_step, defaults);
  for (std::size_t i = 0; i < agents.size(); ++i) {
    const Json& a = agents[i];
    pas::orca::AgentParams<Real> p;
    p.neighbor_dist = in(a["neighborDist"]);
    p.max_neighbors = static_cast<std::size_t>(a["maxNeighbors"].num());
    p.time_horizon = in(a["timeHorizon"]);
    p.time_horizon_obst = in(a["timeHorizonObst"]);
    p.radius = in(a["radius"]);
    p.max_speed = in(a["maxSpeed"]);
    const std::size_t id = sim.add_agent(in2(a["position"]), p, in2(a["velocity"]));
    EXPECT_EQ(id, i);
  }
  if (scenario.has("obstacles")) {
    const Json& obstacles = scenario["obstacles"];
    for (std::size_t o = 0; o < obstacles.size(); ++o) {
      std::vector<pas::orca::Vector2<Real>> vertices;
      const Json& vs = obstacles[o]["vertices"];
      for (std::size_t k = 0; k < vs.size(); ++k) vertices.push_back(in2(vs[k]));
      const std::size_t first = sim.add_obstacle(vertices);
      if (obstacles[o].has("vertex_ids") && obstacles[o]["vertex_ids"].size() > 0) {
        EXPECT_EQ(first, static_cast<std::size_t>(obstacles[o]["vertex_ids"][0].num()))
            << "obstacle " << o;
      }
    }
  }
  sim.process_obstacles();

  ReplayReport<Real> report;
  for (std::size_t k = 0; k < steps.size(); ++k) {
    const Json& step = steps[k];
    const Json& pref = step["pref_velocities"];
    for (std::size_t i = 0; i < agents.size(); ++i) {
      sim.set_agent_pref_velocity(i, vec2<Real>(pref[i]));
    }
    sim.do_step();

    const Json& positions = step["positions"];
    const Json& velocities = step["velocities"];
    bool exact = true;
    for (std::size_t i = 0; i < agents.size(); ++i) {
      const auto p = sim.agent_position(i);
      const auto v = sim.agent_velocity(i);
      const auto p_ref = vec2<Real>(positions[i]);
      const auto v_ref = vec2<Real>(velocities[i]);
      exact = exact && p == p_ref && v == v_ref;
      const double err = std::max({std::abs(double(p.x) - double(p_ref.x)),
                                   std::abs(double(p.y) - double(p_ref.y)),
                                   std::abs(double(v.x) - double(v_ref.x)),
                                   std::abs(double(v.y) - double(v_ref.y))});
      // NaN must fail too.
      if (!(err <= report.max_error)) report.max_error = std::isnan(err) ? HUGE_VAL : err;
      if (expect) {
        EXPECT_LE(err, tolerance) << "step " << k + 1 << " agent " << i;
      }

      if (step.has("agent_neighbors")) {
        const Json& ref = step["agent_neighbors"][i];
        std::vector<std::size_t> expected;
        for (std::size_t n = 0; n < ref.size(); ++n) {
          expected.push_back(static_cast<std::size_t>(ref[n].num()));
        }
        if (sim.agent_neighbors(i) != expected) ++report.neighbor_mismatches;
      }
      if (step.has("obstacle_neighbors")) {
        const Json& ref = step["obstacle_neighbors"][i];
        std::vector<std::size_t> expected;
        for (std::size_t n = 0; n < ref.size(); ++n) {
          expected.push_back(static_cast<std::size_t>(ref[n].num()));
        }
        if (sim.agent_obstacle_neighbors(i) != expected) ++report.obstacle_neighbor_mismatches;
      }
      if (compare_lines && step.has("orca_lines")) {
        const Json& ref = step["orca_lines"][i];
        const auto lines = sim.agent_orca_lines(i);
        bool same = lines.size() == ref.size();
        for (std::size_t n = 0; same && n < ref.size(); ++n) {
          const Json& l = ref[n];
          same = lines[n].point.x == static_cast<Real>(l[0].num()) &&
                 lines[n].point.y == static_cast<Real>(l[1].num()) &&
                 lines[n].direction.x == static_cast<Real>(l[2].num()) &&
                 lines[n].direction.y == static_cast<Real>(l[3].num());
        }
        if (!same) ++report.line_mismatches;
      }
    }
    ++report.steps;
    if (exact) ++report.exact_steps;
  }
  return report;
}

class OrcaGoldenFloat32Test : public testing::TestWithParam<std::string> {};
class OrcaGoldenFloat64Test : public testing::TestWithParam<std::string> {};

TEST_P(OrcaGoldenFloat32Test, MatchesRvo2BitForBit) {
  const auto report = replay<float>(GetParam(), 1e-5, true);
  std::cout << "[ golden   ] " << test_name(GetParam()) << ": " << report.exact_steps << "/"
            << report.steps << " steps bit-exact, max |error| " << report.max_error << "\n";
  ASSERT_GT(report.steps, 0);
  EXPECT_EQ(report.exact_steps, report.steps) << "max |error| " << report.max_error;
  EXPECT_EQ(report.neighbor_mismatches, 0);
  EXPECT_EQ(report.obstacle_neighbor_mismatches, 0);
  EXPECT_EQ(report.line_mismatches, 0);
}

TEST_P(OrcaGoldenFloat64Test, MatchesDoubleRvo2To1e9) {
  // The closer of the two input readings (see the top of this file).
  auto report = replay<double>(GetParam(), 1e-9, false, Inputs::kAsRecorded, false);
  const char* reading = "inputs as recorded";
  const auto nine_digits = replay<double>(GetParam(), 1e-9, false, Inputs::kNineDigits, false);
  if (nine_digits.max_error < report.max_error) {
    report = nine_digits;
    reading = "inputs read as %.9g decimals";
  }
  std::cout << "[ golden   ] float64/" << test_name(GetParam()) << " (" << reading
            << "): " << report.exact_steps << "/" << report.steps
            << " steps bit-exact, max |error| " << report.max_error << "\n";
  ASSERT_GT(report.steps, 0);
  EXPECT_LE(report.max_error, 1e-9);
  EXPECT_EQ(report.neighbor_mismatches, 0);
  EXPECT_EQ(report.obstacle_neighbor_mismatches, 0);
}

// Every float32 scenario is replayed; so is the float64 folder. An empty folder is an error.
TEST(OrcaGoldenDataTest, ScenarioFilesArePresent) {
  EXPECT_FALSE(scenario_files(golden_dir()).empty()) << golden_dir();
  EXPECT_FALSE(scenario_files(golden_dir() / "float64").empty()) << golden_dir() / "float64";
}

TEST(OrcaGoldenJsonTest, ParsesNumbersExactly) {
  const Json j =
      JsonParser(R"({"a": [0.30000001192092896, -1e-3, 2, "x\"y"], "b": null})").parse_document();
  EXPECT_EQ(static_cast<float>(j["a"][0].num()), 0.3f);
  EXPECT_EQ(j["a"][1].num(), -0.001);
  EXPECT_EQ(j["a"][2].num(), 2.0);
  EXPECT_EQ(j["a"][3].text, "x\"y");
  EXPECT_THROW(JsonParser("[1, 2").parse_document(), std::runtime_error);
  EXPECT_THROW(JsonParser("{\"a\": 1} x").parse_document(), std::runtime_error);
}

INSTANTIATE_TEST_SUITE_P(Scenarios, OrcaGoldenFloat32Test,
                         testing::ValuesIn(scenario_files(golden_dir())),
                         [](const testing::TestParamInfo<std::string>& info) {
                           return test_name(info.param);
                         });
INSTANTIATE_TEST_SUITE_P(Scenarios, OrcaGoldenFloat64Test,
                         testing::ValuesIn(scenario_files(golden_dir() / "float64")),
                         [](const testing::TestParamInfo<std::string>& info) {
                           return test_name(info.param);
                         });
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(OrcaGoldenFloat32Test);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(OrcaGoldenFloat64Test);

}  // namespace
