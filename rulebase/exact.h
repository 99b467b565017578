#pragma once
// Exact arithmetic for the rule semantics (rules.md section 2: "exact real arithmetic").
//
// BigInt is an arbitrary-precision signed integer; BigRational a fraction of two BigInts.
// Every double is a dyadic rational, so observations convert exactly (FromDouble). Decimal
// literals ("0.1", "1e-3") convert exactly too (FromDecimal). These types are used by the
// checker (constant folding), the exact reference evaluator and by anyone who needs the exact
// value of a rule constant (the solver builds Z3 rationals from Rational::num/den strings).
// Speed is not a goal: the hot path is the compiled evaluator.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "rulebase/expr.h"

namespace rbs::rulebase {

class BigInt {
 public:
  BigInt() = default;
  BigInt(std::int64_t v);  // NOLINT: implicit on purpose, integers are BigInts

  // Decimal digits with an optional leading '-'. Precondition: well formed.
  static BigInt FromString(const std::string& digits);
  std::string ToString() const;

  bool IsZero() const { return mag_.empty(); }
  int Sign() const { return mag_.empty() ? 0 : (neg_ ? -1 : 1); }
  BigInt Abs() const;

  friend BigInt operator+(const BigInt& a, const BigInt& b);
  friend BigInt operator-(const BigInt& a, const BigInt& b);
  friend BigInt operator*(const BigInt& a, const BigInt& b);
  BigInt operator-() const;
  friend int Compare(const BigInt& a, const BigInt& b);
  friend bool operator==(const BigInt& a, const BigInt& b) { return Compare(a, b) == 0; }

  BigInt ShiftLeft(int bits) const;
  // Truncating division of magnitudes with remainder; precondition: d != 0.
  static void DivMod(const BigInt& n, const BigInt& d, BigInt* q, BigInt* r);
  static BigInt Gcd(BigInt a, BigInt b);
  double ToDouble() const;

 private:
  static int CompareMag(const std::vector<std::uint32_t>& a, const std::vector<std::uint32_t>& b);
  static std::vector<std::uint32_t> AddMag(const std::vector<std::uint32_t>& a,
                                           const std::vector<std::uint32_t>& b);
  static std::vector<std::uint32_t> SubMag(const std::vector<std::uint32_t>& a,
                                           const std::vector<std::uint32_t>& b);
  void Trim();

  bool neg_ = false;
  std::vector<std::uint32_t> mag_;  // little-endian base 2^32 limbs, no leading zeros
};

// num/den with den > 0. Not necessarily reduced unless Reduce() was called (comparisons work
// on any representation).
class BigRational {
 public:
  BigRational() : num_(0), den_(1) {}
  BigRational(BigInt num, BigInt den);  // precondition: den != 0
  static BigRational FromDouble(double v);  // exact; precondition: finite
  // "5", "-0.5", "1e-3", "2.5E+2"; std::nullopt when malformed.
  static std::optional<BigRational> FromDecimal(const std::string& text);
  static BigRational FromRational(const Rational& r);

  const BigInt& num() const { return num_; }
  const BigInt& den() const { return den_; }
  int Sign() const { return num_.Sign(); }
  BigRational Reduced() const;
  // To the expr.h form (reduced, with the nearest double).
  Rational ToRational() const;
  double ToDouble() const;

  friend BigRational operator+(const BigRational& a, const BigRational& b);
  friend BigRational operator-(const BigRational& a, const BigRational& b);
  friend BigRational operator*(const BigRational& a, const BigRational& b);
  friend BigRational operator/(const BigRational& a, const BigRational& b);  // b != 0
  BigRational operator-() const;
  friend int Compare(const BigRational& a, const BigRational& b);

 private:
  BigInt num_, den_;
};

// Three-way comparisons (-1, 0, 1), also found by qualified lookup.
int Compare(const BigInt& a, const BigInt& b);
int Compare(const BigRational& a, const BigRational& b);

}  // namespace rbs::rulebase
