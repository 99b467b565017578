#pragma once
// Sizes of the long loops of the test suite, and which assertions a sanitized build keeps.
//
// The ASan + UBSan build (`make sanitize`, RBS_SANITIZE or RBS_BUILD_FUZZERS, run in CI)
// defines RBS_TEST_SANITIZED. Its code runs 5 to 15 times slower, so it runs every test case
// with the long loops cut: `Scaled(n)` is n in a normal build and n / 10 (at least `min`) in a
// sanitized one. What such a build checks is that the code paths have no memory error, leak or
// undefined behaviour; every other assertion still holds at the smaller size.
//
// The one kind that does not is a learning outcome (a trained agent crashes less, PPO reaches a
// return): it needs the full budget. `CHECK_LEARNED(cond)` is CHECK(cond) in a normal build and
// nothing in a sanitized one; `make test` always checks it. Use it for nothing else.
#include <algorithm>

namespace rbs::test {

#ifdef RBS_TEST_SANITIZED
inline constexpr bool kSanitized = true;
#else
inline constexpr bool kSanitized = false;
#endif

// n in a normal build; n / 10, but at least `min`, in a sanitized one.
constexpr int Scaled(int n, int min = 1) { return kSanitized ? std::max(n / 10, min) : n; }

}  // namespace rbs::test

#define CHECK_LEARNED(...)                                  \
  do {                                                      \
    if (!::rbs::test::kSanitized) CHECK(__VA_ARGS__);       \
  } while (false)
