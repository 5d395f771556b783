// Errors of cgtool. InputError: the input (trajectory file, options) is unusable; the message
// names the file or key and the allowed range, and tumbler-cg exits with code 2.
#pragma once

#include <stdexcept>

namespace tumbler::cg {

class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace tumbler::cg
