// Shared by the core's sources: angle constants, the validation helper and the rule of one
// parameter, which the *Params tables (for_each_field) attach to every field.
#pragma once

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace pas {

constexpr double kPi = 3.141592653589793;
constexpr double kTwoPi = 6.283185307179586;
// The angle a wrapped into [-pi, pi) [rad].
inline double wrap_angle(double a) {
  a = std::fmod(a + kPi, 2 * kPi);
  if (a < 0) a += 2 * kPi;
  return a - kPi;
}
// A laser field of view within this of 2*pi is a full circle.
constexpr double kFullCircleTolerance = 1e-12;

// Throws std::invalid_argument("<name> must be <rule>, got <value>") unless ok.
inline void require(bool ok, const char* name, const char* rule, double value) {
  if (!ok) {
    std::ostringstream msg;
    msg << name << " must be " << rule << ", got " << value;
    throw std::invalid_argument(msg.str());
  }
}

// The valid values of one parameter. Numbers: finite and lo <= v <= hi (lo < v when lo_open);
// an infinite bound is no bound. Enums: choices[v] names value v. Booleans: any value.
struct ParamRule {
  static constexpr double kNone = std::numeric_limits<double>::infinity();
  double lo = -kNone;
  double hi = kNone;
  bool lo_open = false;
  const char* const* choices = nullptr;
  int num_choices = 0;

  static constexpr ParamRule any() { return {}; }
  static constexpr ParamRule at_least(double lo) { return {lo, kNone, false}; }
  static constexpr ParamRule above(double lo) { return {lo, kNone, true}; }
  static constexpr ParamRule in(double lo, double hi) { return {lo, hi, false}; }
  static constexpr ParamRule above_up_to(double lo, double hi) { return {lo, hi, true}; }
  template <int N>
  static constexpr ParamRule one_of(const char* const (&names)[N]) {
    return {-kNone, kNone, false, names, N};
  }

  bool admits(double v) const {
    return std::isfinite(v) && (lo_open ? v > lo : v >= lo) && v <= hi;
  }

  // "> 0", ">= 0", "in [1, 64]", "in (0, 6.28319]", "finite", "'a' or 'b'".
  std::string text() const {
    std::ostringstream s;
    if (choices) {
      for (int k = 0; k < num_choices; ++k)
        s << (k == 0 ? "" : (k + 1 == num_choices ? " or " : ", ")) << "'" << choices[k] << "'";
    } else if (std::isinf(lo) && std::isinf(hi)) {
      s << "finite";
    } else if (std::isinf(hi)) {
      s << (lo_open ? "> " : ">= ") << lo;
    } else {
      s << "in " << (lo_open ? "(" : "[") << lo << ", " << hi << "]";
    }
    return s.str();
  }
};

// Checks every field of a *Params struct against its rule; throws std::invalid_argument naming
// prefix + key. Cross-field rules (max >= min, ...) stay in the struct's validate().
template <typename Params>
void validate_fields(const Params& p, const char* prefix) {
  Params::for_each_field(p, [prefix](const char* key, const auto& value, const ParamRule& rule) {
    using T = std::decay_t<decltype(value)>;
    const std::string name = std::string(prefix) + key;
    if constexpr (std::is_enum_v<T>) {
      const int v = static_cast<int>(value);
      require(v >= 0 && v < rule.num_choices, name.c_str(), rule.text().c_str(), v);
    } else if constexpr (!std::is_same_v<T, bool>) {
      if (!rule.admits(static_cast<double>(value)))
        require(false, name.c_str(), rule.text().c_str(), static_cast<double>(value));
    }
  });
}

}  // namespace pas
