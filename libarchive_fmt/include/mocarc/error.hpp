// error.hpp: errors as values at the library boundary (STYLE.md habit 5).
// The library never prints or exits; the CLI maps ErrorKind to exit codes (README "Exit codes").
#pragma once

#include <string>
#include <utility>
#include <variant>

namespace mocarc {

// The kind decides the exit code of the tools; the values are the documented exit codes.
enum class ErrorKind : int {
  verification = 1,  // archive damaged, checksum mismatch, bound exceeded
  usage = 2,         // bad arguments
  input = 3,         // input file missing, unreadable or invalid (also: archive of a newer major version)
  output = 4,        // output exists (without --force) or cannot be written
};

struct Error {
  ErrorKind kind = ErrorKind::input;
  std::string message;  // complete sentence naming the file and what is wrong
};

inline Error input_error(std::string message) { return {ErrorKind::input, std::move(message)}; }
inline Error output_error(std::string message) { return {ErrorKind::output, std::move(message)}; }
inline Error verification_error(std::string message) { return {ErrorKind::verification, std::move(message)}; }
inline Error usage_error(std::string message) { return {ErrorKind::usage, std::move(message)}; }

// Result<T>: a value or an Error (std::expected is C++23; this is the part of it we need).
template <class T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}        // NOLINT(google-explicit-constructor)
  Result(Error error) : v_(std::move(error)) {}    // NOLINT(google-explicit-constructor)
  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  T& value() & { return std::get<0>(v_); }
  const T& value() const& { return std::get<0>(v_); }
  T&& value() && { return std::get<0>(std::move(v_)); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  const Error& error() const { return std::get<1>(v_); }

 private:
  std::variant<T, Error> v_;
};

// Status: success or an Error.
class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(Error error) : error_(std::move(error)), ok_(false) {}  // NOLINT(google-explicit-constructor)
  bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  const Error& error() const { return error_; }

 private:
  Error error_{};
  bool ok_ = true;
};

}  // namespace mocarc

// Propagate an error from an expression returning Status or Result<T>.
#define MOCARC_TRY(expr)                         \
  do {                                           \
    auto mocarc_try_r_ = (expr);                 \
    if (!mocarc_try_r_.ok()) return mocarc_try_r_.error(); \
  } while (0)
