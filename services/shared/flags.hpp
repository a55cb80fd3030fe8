// A small flag parser for the command line tools: --name value and --switch, with a clear message
// for unknown flags, missing values and bad numbers (the caller exits with code 2).
#pragma once

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "status/result.hpp"

namespace activesense::cli {

struct Flags {
  std::map<std::string, std::string> values;
  std::set<std::string> switches;
  bool has(const std::string& name) const { return values.count(name) || switches.count(name); }
  std::optional<std::string> get(const std::string& name) const {
    auto it = values.find(name);
    if (it == values.end()) return std::nullopt;
    return it->second;
  }
};

// `with_value` names the flags that take a value, `switches` those that do not.
inline Result<Flags> parse_flags(const std::vector<std::string>& args,
                                 const std::set<std::string>& with_value,
                                 const std::set<std::string>& switches) {
  Flags f;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a.rfind("--", 0) != 0) return Result<Flags>::failure("unexpected argument '" + a + "'");
    std::string name = a.substr(2), value;
    const auto eq = name.find('=');
    const bool inline_value = eq != std::string::npos;
    if (inline_value) value = name.substr(eq + 1), name = name.substr(0, eq);
    if (switches.count(name) && !inline_value) {
      f.switches.insert(name);
    } else if (with_value.count(name)) {
      if (!inline_value) {
        if (i + 1 >= args.size()) return Result<Flags>::failure("--" + name + " needs a value");
        value = args[++i];
      }
      f.values[name] = value;
    } else {
      return Result<Flags>::failure("unknown flag --" + name + " (see --help)");
    }
  }
  return f;
}

template <class T>
Result<T> parse_number(const std::string& flag, const std::string& text, T lo, T hi) {
  T v{};
  const char* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (ec != std::errc() || ptr != end)
    return Result<T>::failure("--" + flag + " must be a number, got '" + text + "'");
  if (v < lo || v > hi)
    return Result<T>::failure("--" + flag + " must be between " + std::to_string(lo) + " and " +
                              std::to_string(hi) + ", got " + text);
  return v;
}

// The default thread count: every core.
inline int default_threads() {
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

// Sets `field` from the flag when it is given; the error names the flag and its range.
template <class T>
Status read_number(const Flags& flags, const std::string& name, T& field, T lo, T hi) {
  if (auto v = flags.get(name)) {
    auto n = parse_number<T>(name, *v, lo, hi);
    if (!n) return error_status(n.error());
    field = n.value();
  }
  return ok_status();
}

}  // namespace activesense::cli
