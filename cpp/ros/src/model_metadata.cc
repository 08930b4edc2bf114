#include "pas_ros/model_metadata.h"

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <type_traits>
#include <vector>

namespace pas_ros {

namespace {

[[noreturn]] void fail(const std::string& why) { throw std::runtime_error(why); }

std::uint32_t le32(const std::string& b, std::size_t at) {
  if (at + 4 > b.size()) fail("truncated zip structure");
  return static_cast<std::uint32_t>(static_cast<unsigned char>(b[at])) |
         static_cast<std::uint32_t>(static_cast<unsigned char>(b[at + 1])) << 8 |
         static_cast<std::uint32_t>(static_cast<unsigned char>(b[at + 2])) << 16 |
         static_cast<std::uint32_t>(static_cast<unsigned char>(b[at + 3])) << 24;
}

std::uint16_t le16(const std::string& b, std::size_t at) {
  if (at + 2 > b.size()) fail("truncated zip structure");
  return static_cast<std::uint16_t>(static_cast<unsigned char>(b[at]) |
                                    static_cast<unsigned char>(b[at + 1]) << 8);
}

// ---- a strict JSON reader (objects, arrays, strings, numbers, true/false/null) ----------------

struct Json {
  enum Kind { kNull, kBool, kNumber, kString, kArray, kObject } kind = kNull;
  bool b = false;
  double num = 0;
  std::string str;
  std::vector<Json> items;
  std::map<std::string, Json> fields;
};

class Parser {
 public:
  explicit Parser(const std::string& s) : s_(s) {}

  Json document() {
    Json v = value(0);
    skip_ws();
    if (i_ != s_.size()) fail("metadata.json: trailing characters");
    return v;
  }

 private:
  void skip_ws() {
    while (i_ < s_.size() && (s_[i_] == ' ' || s_[i_] == '\n' || s_[i_] == '\r' || s_[i_] == '\t'))
      ++i_;
  }
  char peek() {
    skip_ws();
    if (i_ >= s_.size()) fail("metadata.json: unexpected end");
    return s_[i_];
  }
  void expect(char c) {
    if (peek() != c) fail(std::string("metadata.json: expected '") + c + "'");
    ++i_;
  }
  bool literal(const char* w) {
    const std::string word(w);
    if (s_.compare(i_, word.size(), word) != 0) return false;
    i_ += word.size();
    return true;
  }

  Json value(int depth) {
    if (depth > 32) fail("metadata.json: nested too deeply");
    Json v;
    const char c = peek();
    if (c == '{') {
      v.kind = Json::kObject;
      ++i_;
      if (peek() == '}') return ++i_, v;
      for (;;) {
        if (peek() != '"') fail("metadata.json: expected a key");
        std::string key = string();
        expect(':');
        v.fields[key] = value(depth + 1);
        if (peek() == ',') { ++i_; continue; }
        expect('}');
        return v;
      }
    }
    if (c == '[') {
      v.kind = Json::kArray;
      ++i_;
      if (peek() == ']') return ++i_, v;
      for (;;) {
        v.items.push_back(value(depth + 1));
        if (peek() == ',') { ++i_; continue; }
        expect(']');
        return v;
      }
    }
    if (c == '"') {
      v.kind = Json::kString;
      v.str = string();
      return v;
    }
    if (literal("true")) { v.kind = Json::kBool; v.b = true; return v; }
    if (literal("false")) { v.kind = Json::kBool; return v; }
    if (literal("null")) return v;
    if (literal("NaN") || literal("Infinity") || literal("-Infinity")) {
      v.kind = Json::kNumber;  // Python's json writes these; never a geometry field
      v.num = NAN;
      return v;
    }
    const char* start = s_.c_str() + i_;
    char* end = nullptr;
    v.num = std::strtod(start, &end);
    if (end == start) fail("metadata.json: bad value");
    v.kind = Json::kNumber;
    i_ += static_cast<std::size_t>(end - start);
    return v;
  }

  std::string string() {
    expect('"');
    std::string out;
    while (i_ < s_.size() && s_[i_] != '"') {
      char c = s_[i_++];
      if (c == '\\') {
        if (i_ >= s_.size()) break;
        const char e = s_[i_++];
        if (e == 'u') {  // keep the escape as-is: no geometry field needs it decoded
          if (i_ + 4 > s_.size()) break;
          out += "\\u" + s_.substr(i_, 4);
          i_ += 4;
          continue;
        }
        static const std::string from = "\"\\/bfnrt", to = "\"\\/\b\f\n\r\t";
        const auto k = from.find(e);
        if (k == std::string::npos) fail("metadata.json: bad escape");
        c = to[k];
      }
      out += c;
    }
    if (i_ >= s_.size()) fail("metadata.json: unterminated string");
    ++i_;
    return out;
  }

  const std::string& s_;
  std::size_t i_ = 0;
};

const Json& field(const Json& obj, const std::string& key, const std::string& path) {
  if (obj.kind != Json::kObject) fail("metadata.json: " + path + " is not an object");
  const auto it = obj.fields.find(key);
  if (it == obj.fields.end()) fail("metadata.json: no " + path + key);
  return it->second;
}

double number(const Json& obj, const std::string& key, const std::string& path) {
  const Json& v = field(obj, key, path);
  if (v.kind != Json::kNumber || !std::isfinite(v.num))
    fail("metadata.json: " + path + key + " is not a finite number");
  return v.num;
}

int integer(const Json& obj, const std::string& key, const std::string& path) {
  const double x = number(obj, key, path);
  if (x != std::floor(x) || std::fabs(x) > 1e9)
    fail("metadata.json: " + path + key + " is not an integer");
  return static_cast<int>(x);
}

std::string text(const Json& obj, const std::string& key, const std::string& path) {
  const Json& v = field(obj, key, path);
  if (v.kind != Json::kString) fail("metadata.json: " + path + key + " is not a string");
  return v.str;
}

// The "prior" of a policy that corrects obs-orca and the config values its obs-orca used.
void read_obs_orca_config(const Json& doc, ModelGeometry& g);

void read_prior(const Json& doc, ModelGeometry& g) {
  g.prior = text(doc, "prior", "");
  if (g.prior != "obs-orca")
    fail("metadata.json: prior '" + g.prior + "' (pas_driver computes obs-orca's action only)");
  read_obs_orca_config(doc, g);
}

// The "shield" of a policy inside obs-orca's ORCA step (holonomic only).
void read_shield(const Json& doc, ModelGeometry& g) {
  g.shield = text(doc, "shield", "");
  if (g.shield != "obs-orca")
    fail("metadata.json: shield '" + g.shield + "' (pas_driver has the obs-orca shield only)");
  if (g.kinematics != "holonomic")
    fail("metadata.json: shield obs-orca with kinematics '" + g.kinematics +
         "' (the shield takes a holonomic velocity)");
  g.robot_max_accel = number(field(doc, "limits", ""), "robot_max_accel", "limits.");
  read_obs_orca_config(doc, g);
}

// The config values obs-orca had in training (a prior's or a shield's).
void read_obs_orca_config(const Json& doc, ModelGeometry& g) {
  const Json& config = field(doc, "config", "");
  const Json& orca = field(config, "robot_orca", "config.");
  pas::RobotOrcaParams::for_each_field(g.robot_orca, [&](const char* key, auto& value,
                                                         const pas::ParamRule&) {
    using T = std::decay_t<decltype(value)>;
    // Exported before the field existed: RVO2's half share, the value they were trained with.
    if (std::string(key) == "responsibility" && !orca.fields.count(key)) return;
    value = std::is_integral_v<T> ? static_cast<T>(integer(orca, key, "config.robot_orca."))
                                  : static_cast<T>(number(orca, key, "config.robot_orca."));
  });
  const Json& sc = field(field(config, "env", "config."), "scenario", "config.env.");
  g.robot_radius = number(sc, "robot_radius", "config.env.scenario.");
  g.orca_radius_pad = number(sc, "orca_radius_pad", "config.env.scenario.");
  g.robot_max_speed = number(sc, "robot_max_speed", "config.env.scenario.");
  const Json& env = field(config, "env", "config.");
  if (env.fields.count("tracker")) {
    const Json& tr = field(env, "tracker", "config.env.");
    g.tracker.alpha = number(tr, "alpha", "config.env.tracker.");
    g.tracker.max_gap = static_cast<int>(integer(tr, "max_gap", "config.env.tracker."));
    try {
      g.tracker.validate();
    } catch (const std::invalid_argument& e) {
      fail(std::string("metadata.json: config.env.") + e.what());
    }
  }
}

}  // namespace

std::string zip_stored_member(const std::string& b, const std::string& suffix) {
  // End of central directory: the last "PK\5\6" within 64 KiB + 22 bytes of the end.
  if (b.size() < 22) fail("not a zip archive (too short)");
  std::size_t eocd = std::string::npos;
  const std::size_t lo = b.size() > 65557 ? b.size() - 65557 : 0;
  for (std::size_t i = b.size() - 22 + 1; i-- > lo;) {
    if (le32(b, i) == 0x06054b50u) { eocd = i; break; }
  }
  if (eocd == std::string::npos) fail("not a zip archive (no end of central directory)");
  std::size_t entries = le16(b, eocd + 10);
  std::uint64_t cd = le32(b, eocd + 16);
  if (entries == 0xFFFF || cd == 0xFFFFFFFFu) {  // zip64: its end record precedes the locator
    if (eocd < 20 || le32(b, eocd - 20) != 0x07064b50u) fail("zip64 archive without a locator");
    const std::uint64_t rec = le32(b, eocd - 12) | static_cast<std::uint64_t>(le32(b, eocd - 8))
                                                       << 32;
    if (rec + 56 > b.size() || le32(b, rec) != 0x06064b50u) fail("bad zip64 end record");
    entries = le32(b, rec + 32);
    cd = le32(b, rec + 48) | static_cast<std::uint64_t>(le32(b, rec + 52)) << 32;
  }
  std::size_t at = static_cast<std::size_t>(cd);
  for (std::size_t n = 0; n < entries; ++n) {
    if (le32(b, at) != 0x02014b50u) fail("bad zip central directory");
    const std::uint16_t method = le16(b, at + 10);
    std::uint64_t csize = le32(b, at + 20), usize = le32(b, at + 24);
    const std::size_t name_len = le16(b, at + 28), extra_len = le16(b, at + 30),
                      comment_len = le16(b, at + 32);
    std::uint64_t local = le32(b, at + 42);
    if (at + 46 + name_len > b.size()) fail("truncated zip central directory");
    const std::string name = b.substr(at + 46, name_len);
    if (name.size() >= suffix.size() &&
        name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0) {
      // zip64 extra field (id 1): the 0xFFFFFFFF fields, in order usize, csize, offset.
      std::size_t e = at + 46 + name_len;
      const std::size_t e_end = e + extra_len;
      while (e + 4 <= e_end) {
        const std::uint16_t id = le16(b, e), len = le16(b, e + 2);
        if (id == 1) {
          std::size_t f = e + 4;
          auto next64 = [&]() {
            const std::uint64_t v = le32(b, f) | static_cast<std::uint64_t>(le32(b, f + 4)) << 32;
            f += 8;
            return v;
          };
          if (usize == 0xFFFFFFFFu) usize = next64();
          if (csize == 0xFFFFFFFFu) csize = next64();
          if (local == 0xFFFFFFFFu) local = next64();
        }
        e += 4 + len;
      }
      if (method != 0)
        fail(name + " is compressed (method " + std::to_string(method) +
             "); pas.export stores it uncompressed: re-export the policy");
      if (csize != usize || usize > (64u << 20)) fail(name + ": implausible size");
      if (le32(b, local) != 0x04034b50u) fail("bad zip local header");
      const std::uint64_t data = local + 30 + le16(b, local + 26) + le16(b, local + 28);
      if (data + usize > b.size()) fail(name + ": truncated");
      return b.substr(static_cast<std::size_t>(data), static_cast<std::size_t>(usize));
    }
    at += 46 + name_len + extra_len + comment_len;
  }
  fail("no " + suffix + " in the archive (not written by pas.export?)");
}

ModelGeometry parse_model_geometry(const std::string& json) {
  const Json doc = Parser(json).document();
  ModelGeometry g;
  if (text(doc, "format", "") != "pas-policy") fail("metadata.json: format is not pas-policy");
  g.method = text(doc, "method", "");
  g.kinematics = text(doc, "kinematics", "");
  if (g.kinematics != "unicycle" && g.kinematics != "holonomic")
    fail("metadata.json: kinematics '" + g.kinematics + "'");
  const Json& grid = field(doc, "grid", "");
  g.frames = integer(grid, "frames", "grid.");
  g.rows = integer(grid, "rows", "grid.");
  g.cols = integer(grid, "cols", "grid.");
  g.resolution = number(grid, "resolution", "grid.");
  g.fov_radius = number(grid, "fov_radius", "grid.");
  const Json& ha = field(grid, "heading_aligned", "grid.");
  if (ha.kind != Json::kBool) fail("metadata.json: grid.heading_aligned is not a boolean");
  g.heading_aligned = ha.b;
  if (text(grid, "dtype", "grid.") != "uint8") fail("metadata.json: grid.dtype is not uint8");
  g.time_step = number(field(doc, "limits", ""), "time_step", "limits.");
  const Json& laser = field(doc, "laser", "");
  g.num_beams = integer(laser, "num_beams", "laser.");
  g.laser_fov = number(laser, "fov", "laser.");
  g.range_min = number(laser, "range_min", "laser.");
  g.range_max = number(laser, "range_max", "laser.");
  if (doc.fields.count("prior")) read_prior(doc, g);
  if (doc.fields.count("shield")) read_shield(doc, g);
  return g;
}

ModelGeometry read_model_geometry(const std::string& path) {
  try {
    std::ifstream f(path, std::ios::binary);
    if (!f) fail("cannot open the model file");
    f.seekg(0, std::ios::end);
    const std::streamoff size = f.tellg();
    if (size < 0 || size > (std::streamoff(1) << 30)) fail("not a model file (size)");
    f.seekg(0);
    std::string bytes(static_cast<std::size_t>(size), '\0');
    if (!f.read(&bytes[0], size)) fail("read failed");
    return parse_model_geometry(zip_stored_member(bytes, "/extra/metadata.json"));
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
}

}  // namespace pas_ros
