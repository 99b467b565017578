// Internal to rl/: helpers shared by the checkpoint and config readers and writers.
#pragma once
#include <cstdint>
#include <sstream>
#include <string>

namespace rbs::rl::detail {

// `v` with 17 significant digits: a double printed so reads back to the same bits.
template <typename T>
std::string Str(T v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

// 64-bit FNV-1a of `bytes`: the checksum of a policy checkpoint's payload.
inline std::uint64_t Fnv1a(const std::string& bytes) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  return h;
}

}  // namespace rbs::rl::detail
