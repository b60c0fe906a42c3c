// Errors as values: Status (ok or an error message) and Result<T> (a value or an error).
// Nothing throws across a library or plugin boundary; callers check ok() and propagate.
#pragma once

#include <string>
#include <string_view>
#include <utility>
#include <variant>

namespace mf {

class Status {
 public:
  Status() = default;  // ok

  static Status success() { return Status(); }
  static Status error(std::string message) { return Status(std::move(message), false); }

  bool ok() const { return ok_; }
  const std::string& message() const { return message_; }

  // "prefix: message" for an error; an ok status stays ok.
  Status with_prefix(std::string_view prefix) const {
    if (ok_) return *this;
    std::string m(prefix);
    if (!m.empty()) m += ": ";
    m += message_;
    return Status(std::move(m), false);
  }

 private:
  Status(std::string message, bool ok) : ok_(ok), message_(std::move(message)) {}
  bool ok_ = true;
  std::string message_;
};

inline Status ok_status() {
  return Status();
}

// A value of type T, or the error that prevented it.
template <class T>
class Result {
 public:
  Result(T value) : v_(std::move(value)) {}         // NOLINT(implicit)
  Result(Status status) : v_(std::move(status)) {}  // NOLINT(implicit); must be an error
  bool ok() const { return v_.index() == 0; }
  // The error; an ok status when a value is held.
  Status status() const { return ok() ? Status() : std::get<1>(v_); }
  T& value() & { return std::get<0>(v_); }
  const T& value() const& { return std::get<0>(v_); }
  T&& value() && { return std::get<0>(std::move(v_)); }
  T* operator->() { return &std::get<0>(v_); }
  const T* operator->() const { return &std::get<0>(v_); }
  T& operator*() & { return std::get<0>(v_); }

 private:
  std::variant<T, Status> v_;
};

}  // namespace mf

// Returns the status of `expr` from the enclosing function when it is an error.
#define MF_RETURN_IF_ERROR(expr)                     \
  do {                                               \
    ::mf::Status mf_status_tmp_ = (expr);            \
    if (!mf_status_tmp_.ok()) return mf_status_tmp_; \
  } while (0)
