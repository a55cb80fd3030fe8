// A small flag parser for the command line tools: --name value and --switch, with a clear message
// for unknown flags, missing values, repeated flags and bad numbers (the caller exits with code 2).
#pragma once

#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <type_traits>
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
      // A flag given twice is a mistake to report, not a silent "the last one wins".
      if (!f.values.emplace(name, value).second)
        return Result<Flags>::failure("--" + name + " is given twice");
    } else {
      return Result<Flags>::failure("unknown flag --" + name + " (see --help)");
    }
  }
  return f;
}

// A number in plain decimal: digits with an optional leading '-', fraction and exponent (its sign
// may be '+', as JSON writes it). Refused: nan, inf, values beyond the type's range (1e999), hex
// floats, a leading '+', whitespace and trailing characters. The range check is written so that it
// cannot pass a NaN.
template <class T>
Result<T> parse_number(const std::string& flag, const std::string& text, T lo, T hi) {
  const auto range_text = [&]() {
    if constexpr (std::is_floating_point_v<T>) {
      std::ostringstream os;
      os << std::setprecision(15) << lo << " and " << hi;
      return os.str();
    } else {
      return std::to_string(lo) + " and " + std::to_string(hi);
    }
  };
  const auto bad = [&](const std::string& why) {
    return Result<T>::failure("--" + flag + " must be a number between " + range_text() +
                              ", got '" + text + "'" + why);
  };
  if (text.empty() || text.size() > 64) return bad("");
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char ch = text[i];
    const bool exponent_sign = ch == '+' && i > 0 && (text[i - 1] == 'e' || text[i - 1] == 'E');
    if (!(std::isdigit(static_cast<unsigned char>(ch)) || ch == '-' || ch == '.' || ch == 'e' ||
          ch == 'E' || exponent_sign))
      return bad("");
  }
  T v{};
  const char* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (ec == std::errc::result_out_of_range) return bad(" (out of range)");
  if (ec != std::errc() || ptr != end) return bad("");
  if constexpr (std::is_floating_point_v<T>)
    if (!std::isfinite(v)) return bad("");
  if (!(v >= lo && v <= hi)) return bad("");
  return v;
}

// The exit code of an error: 2 for bad input (the user can fix it), 1 for everything else.
inline int exit_code(ErrorKind kind) { return kind == ErrorKind::kInvalidArgument ? 2 : 1; }

// Refuses, before any work is done, an output file that cannot be written: a directory, a path
// whose directory does not exist, or one the process may not create (--out /proc/x). A file made
// only to test is removed again.
inline Status check_output_file(const std::string& flag, const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (path.empty()) return error_status("--" + flag + " must name a file");
  if (fs::is_directory(path, ec))
    return error_status("--" + flag + " " + path + " is a directory, not a file");
  const fs::path parent = fs::path(path).parent_path();
  if (!parent.empty() && !fs::is_directory(parent, ec))
    return error_status("--" + flag + " " + path + ": directory " + parent.string() +
                        " does not exist");
  const auto cannot = [&] {
    return error_status("--" + flag + " " + path + " cannot be written: " + std::strerror(errno));
  };
  if (fs::exists(path, ec)) {
    std::ofstream probe(path, std::ios::app);  // appends nothing: the file is unchanged
    if (!probe) return cannot();
    return ok_status();
  }
  // A file that does not exist yet is never created here, not even for a moment: a reader
  // looping on the path (a robot on `policy pull`'s file) would see it empty. A hidden file of
  // its own name in the same directory shows the directory takes files.
  std::string probe = (parent.empty() ? fs::path(".") : parent).string() + "/." +
                      fs::path(path).filename().string() + ".probe-XXXXXX";
  const int fd = mkstemp(probe.data());
  if (fd < 0) return cannot();
  close(fd);
  unlink(probe.c_str());
  return ok_status();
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
