// ExperimentId parsing; see experiment_id.hpp.
#include "wire/experiment_id.hpp"

namespace activesense::wire {
namespace {

bool is_alnum(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9');
}

// What the user typed, shown safely: control bytes escaped, at most 80 characters.
std::string shown(std::string_view text) {
  std::string out;
  for (char c : text.substr(0, 80)) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u >= 0x7f) {
      static constexpr char kHex[] = "0123456789abcdef";
      out += "\\x";
      out += kHex[u >> 4];
      out += kHex[u & 15];
    } else {
      out += c;
    }
  }
  if (text.size() > 80) out += "...";
  return out;
}

Status check_name(std::string_view text, std::string_view field, std::size_t max_length) {
  const auto f = [&] { return std::string(field); };  // made on the error path only
  if (text.empty()) return error_status(f() + " must not be empty");
  if (text.size() > max_length)
    return error_status(f() + " must be at most " + std::to_string(max_length) +
                        " characters, got " + std::to_string(text.size()));
  if (!is_alnum(text.front()))
    return error_status(f() + " must start with a letter or a digit, got '" + shown(text) + "'");
  for (char c : text)
    if (!is_alnum(c) && c != '.' && c != '_' && c != '-')
      return error_status(f() + " may hold only letters, digits, '.', '_' and '-', got '" +
                          shown(text) + "'");
  return ok_status();
}

}  // namespace

Status ExperimentId::check(std::string_view text, std::string_view field) {
  return check_name(text, field, kMaxLength);
}

Result<ExperimentId> ExperimentId::parse(std::string_view text, std::string_view field) {
  if (Status s = check(text, field); !s) return s.error_value();
  return ExperimentId(std::string(text));
}

Status check_process_id(std::string_view text, std::string_view field) {
  return check_name(text, field, kMaxProcessIdLength);
}

Status check_experiment_label(std::string_view text, std::string_view field) {
  if (text.empty() || text.size() > kMaxExperimentLabelBytes)
    return error_status(std::string(field) + " must be 1 to " +
                        std::to_string(kMaxExperimentLabelBytes) + " bytes, got " +
                        std::to_string(text.size()));
  for (unsigned char c : text)
    if (c < 0x20 || c == 0x7f)
      return error_status(std::string(field) + " must not contain control characters");
  return ok_status();
}

}  // namespace activesense::wire
