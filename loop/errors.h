#pragma once
// Errors of the loop library.
//
// InputError is bad input from the caller: an unknown environment name, an unreadable rule or
// config file, a rule base the store refuses, an option that does not fit another. Its message
// is one line that names the option or file and the bad value ("--env must be one of ...; got
// \"moon\""); options are named by their `rbs train` flags, which are also the TrainOptions
// field names. Nothing has been written when it is thrown during setup. Any other exception
// (std::runtime_error) is an I/O failure or a bug.
#include <stdexcept>

namespace rbs::loop {

class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace rbs::loop
