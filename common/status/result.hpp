// Result<T>: a value or a message a user can act on ("episodes_per_batch must be between 1 and
// 10000, got 0"). Errors are values across room boundaries; services turn them into exit code 2,
// an HTTP 400, a log line or a rejected-sample count.
#pragma once

#include <optional>
#include <string>
#include <utility>

namespace activesense {

template <class T>
class Result {
 public:
  Result(T value) : value_(std::move(value)) {}  // NOLINT: implicit by design
  static Result failure(std::string message) {
    Result r;
    r.error_ = std::move(message);
    return r;
  }
  bool ok() const { return value_.has_value(); }
  explicit operator bool() const { return ok(); }
  const std::string& error() const { return error_; }
  T& value() & { return *value_; }
  const T& value() const& { return *value_; }
  T&& value() && { return std::move(*value_); }
  T* operator->() { return &*value_; }
  const T* operator->() const { return &*value_; }

 private:
  Result() = default;
  std::optional<T> value_;
  std::string error_;
};

struct Ok {};
using Status = Result<Ok>;
inline Status ok_status() { return Ok{}; }
inline Status error_status(std::string message) { return Status::failure(std::move(message)); }

}  // namespace activesense
