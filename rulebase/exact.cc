#include "rulebase/exact.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

namespace rbs::rulebase {

using Limbs = std::vector<std::uint32_t>;

BigInt::BigInt(std::int64_t v) {
  neg_ = v < 0;
  std::uint64_t m = neg_ ? ~static_cast<std::uint64_t>(v) + 1 : static_cast<std::uint64_t>(v);
  while (m != 0) {
    mag_.push_back(static_cast<std::uint32_t>(m));
    m >>= 32;
  }
}

void BigInt::Trim() {
  while (!mag_.empty() && mag_.back() == 0) mag_.pop_back();
  if (mag_.empty()) neg_ = false;
}

BigInt BigInt::FromString(const std::string& digits) {
  BigInt r;
  std::size_t i = 0;
  bool neg = false;
  if (i < digits.size() && (digits[i] == '-' || digits[i] == '+')) neg = digits[i++] == '-';
  for (; i < digits.size(); ++i) {
    if (digits[i] < '0' || digits[i] > '9') throw std::logic_error("BigInt: bad digit string");
    std::uint64_t carry = static_cast<std::uint64_t>(digits[i] - '0');
    for (std::uint32_t& limb : r.mag_) {
      const std::uint64_t t = static_cast<std::uint64_t>(limb) * 10 + carry;
      limb = static_cast<std::uint32_t>(t);
      carry = t >> 32;
    }
    if (carry != 0) r.mag_.push_back(static_cast<std::uint32_t>(carry));
  }
  r.neg_ = neg;
  r.Trim();
  return r;
}

std::string BigInt::ToString() const {
  if (mag_.empty()) return "0";
  Limbs m = mag_;
  std::string out;
  while (!m.empty()) {
    std::uint64_t rem = 0;
    for (std::size_t i = m.size(); i-- > 0;) {
      const std::uint64_t cur = (rem << 32) | m[i];
      m[i] = static_cast<std::uint32_t>(cur / 1000000000u);
      rem = cur % 1000000000u;
    }
    while (!m.empty() && m.back() == 0) m.pop_back();
    for (int k = 0; k < 9; ++k) {
      out.push_back(static_cast<char>('0' + rem % 10));
      rem /= 10;
      if (m.empty() && rem == 0) break;
    }
  }
  while (out.size() > 1 && out.back() == '0') out.pop_back();
  if (neg_) out.push_back('-');
  std::reverse(out.begin(), out.end());
  return out;
}

BigInt BigInt::Abs() const {
  BigInt r = *this;
  r.neg_ = false;
  return r;
}

int BigInt::CompareMag(const Limbs& a, const Limbs& b) {
  if (a.size() != b.size()) return a.size() < b.size() ? -1 : 1;
  for (std::size_t i = a.size(); i-- > 0;) {
    if (a[i] != b[i]) return a[i] < b[i] ? -1 : 1;
  }
  return 0;
}

Limbs BigInt::AddMag(const Limbs& a, const Limbs& b) {
  Limbs r(std::max(a.size(), b.size()) + 1, 0);
  std::uint64_t carry = 0;
  for (std::size_t i = 0; i + 1 < r.size(); ++i) {
    const std::uint64_t t = carry + (i < a.size() ? a[i] : 0) + (i < b.size() ? b[i] : 0);
    r[i] = static_cast<std::uint32_t>(t);
    carry = t >> 32;
  }
  r.back() = static_cast<std::uint32_t>(carry);
  return r;
}

Limbs BigInt::SubMag(const Limbs& a, const Limbs& b) {  // |a| >= |b|
  Limbs r(a.size(), 0);
  std::int64_t borrow = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    std::int64_t t = static_cast<std::int64_t>(a[i]) - borrow - (i < b.size() ? b[i] : 0);
    borrow = t < 0 ? 1 : 0;
    if (t < 0) t += (std::int64_t{1} << 32);
    r[i] = static_cast<std::uint32_t>(t);
  }
  return r;
}

BigInt operator+(const BigInt& a, const BigInt& b) {
  BigInt r;
  if (a.neg_ == b.neg_) {
    r.mag_ = BigInt::AddMag(a.mag_, b.mag_);
    r.neg_ = a.neg_;
  } else if (BigInt::CompareMag(a.mag_, b.mag_) >= 0) {
    r.mag_ = BigInt::SubMag(a.mag_, b.mag_);
    r.neg_ = a.neg_;
  } else {
    r.mag_ = BigInt::SubMag(b.mag_, a.mag_);
    r.neg_ = b.neg_;
  }
  r.Trim();
  return r;
}

BigInt BigInt::operator-() const {
  BigInt r = *this;
  if (!r.mag_.empty()) r.neg_ = !r.neg_;
  return r;
}

BigInt operator-(const BigInt& a, const BigInt& b) { return a + (-b); }

BigInt operator*(const BigInt& a, const BigInt& b) {
  BigInt r;
  if (a.mag_.empty() || b.mag_.empty()) return r;
  r.mag_.assign(a.mag_.size() + b.mag_.size(), 0);
  for (std::size_t i = 0; i < a.mag_.size(); ++i) {
    std::uint64_t carry = 0;
    for (std::size_t j = 0; j < b.mag_.size(); ++j) {
      const std::uint64_t t =
          static_cast<std::uint64_t>(a.mag_[i]) * b.mag_[j] + r.mag_[i + j] + carry;
      r.mag_[i + j] = static_cast<std::uint32_t>(t);
      carry = t >> 32;
    }
    r.mag_[i + b.mag_.size()] = static_cast<std::uint32_t>(carry);
  }
  r.neg_ = a.neg_ != b.neg_;
  r.Trim();
  return r;
}

int Compare(const BigInt& a, const BigInt& b) {
  if (a.neg_ != b.neg_) return a.neg_ ? -1 : 1;
  const int c = BigInt::CompareMag(a.mag_, b.mag_);
  return a.neg_ ? -c : c;
}

BigInt BigInt::ShiftLeft(int bits) const {
  if (mag_.empty() || bits == 0) return *this;
  BigInt r;
  r.neg_ = neg_;
  const int limbs = bits / 32, rest = bits % 32;
  r.mag_.assign(static_cast<std::size_t>(limbs), 0);
  std::uint32_t carry = 0;
  for (std::uint32_t limb : mag_) {
    r.mag_.push_back(rest == 0 ? limb : (limb << rest) | carry);
    carry = rest == 0 ? 0 : limb >> (32 - rest);
  }
  if (carry != 0) r.mag_.push_back(carry);
  r.Trim();
  return r;
}

void BigInt::DivMod(const BigInt& n, const BigInt& d, BigInt* q, BigInt* r) {
  if (d.IsZero()) throw std::logic_error("BigInt: division by zero");
  // Binary long division on magnitudes: slow but simple; used only for constants.
  BigInt quo, rem;
  const BigInt dm = d.Abs();
  const int bits = static_cast<int>(n.mag_.size()) * 32;
  for (int i = bits - 1; i >= 0; --i) {
    rem = rem.ShiftLeft(1);
    if ((n.mag_[static_cast<std::size_t>(i / 32)] >> (i % 32)) & 1u) {
      if (rem.mag_.empty()) rem.mag_.push_back(0);
      rem.mag_[0] |= 1u;
    }
    if (CompareMag(rem.mag_, dm.mag_) >= 0) {
      rem.mag_ = SubMag(rem.mag_, dm.mag_);
      rem.Trim();
      const std::size_t limb = static_cast<std::size_t>(i / 32);
      if (quo.mag_.size() <= limb) quo.mag_.resize(limb + 1, 0);
      quo.mag_[limb] |= 1u << (i % 32);
    }
  }
  quo.neg_ = n.neg_ != d.neg_;
  quo.Trim();
  rem.neg_ = n.neg_;
  rem.Trim();
  if (q != nullptr) *q = quo;
  if (r != nullptr) *r = rem;
}

BigInt BigInt::Gcd(BigInt a, BigInt b) {
  a = a.Abs();
  b = b.Abs();
  while (!b.IsZero()) {
    BigInt r;
    DivMod(a, b, nullptr, &r);
    a = b;
    b = r;
  }
  return a;
}

double BigInt::ToDouble() const {
  double r = 0.0;
  for (std::size_t i = mag_.size(); i-- > 0;) r = r * 4294967296.0 + mag_[i];
  return neg_ ? -r : r;
}

// ---------------------------------------------------------------------------------------------

BigRational::BigRational(BigInt num, BigInt den) : num_(std::move(num)), den_(std::move(den)) {
  if (den_.IsZero()) throw std::logic_error("BigRational: zero denominator");
  if (den_.Sign() < 0) {
    num_ = -num_;
    den_ = -den_;
  }
}

BigRational BigRational::FromDouble(double v) {
  if (!std::isfinite(v)) throw std::logic_error("BigRational: non-finite double");
  if (v == 0.0) return BigRational();
  int exp = 0;
  const double frac = std::frexp(v, &exp);  // v = frac * 2^exp, 0.5 <= |frac| < 1
  const auto mant = static_cast<std::int64_t>(std::ldexp(frac, 53));
  exp -= 53;
  BigInt num(mant);
  BigInt den(1);
  if (exp >= 0) {
    num = num.ShiftLeft(exp);
  } else {
    den = den.ShiftLeft(-exp);
  }
  return BigRational(num, den);
}

std::optional<BigRational> BigRational::FromDecimal(const std::string& text) {
  std::size_t i = 0;
  bool neg = false;
  if (i < text.size() && (text[i] == '-' || text[i] == '+')) neg = text[i++] == '-';
  std::string digits;
  int scale = 0;  // value = digits * 10^scale
  bool any = false, dot = false;
  for (; i < text.size(); ++i) {
    const char c = text[i];
    if (c >= '0' && c <= '9') {
      digits.push_back(c);
      any = true;
      if (dot) --scale;
    } else if (c == '.' && !dot) {
      dot = true;
    } else {
      break;
    }
  }
  if (!any) return std::nullopt;
  if (i < text.size() && (text[i] == 'e' || text[i] == 'E')) {
    ++i;
    bool eneg = false;
    if (i < text.size() && (text[i] == '-' || text[i] == '+')) eneg = text[i++] == '-';
    if (i >= text.size()) return std::nullopt;
    long e = 0;
    for (; i < text.size(); ++i) {
      if (text[i] < '0' || text[i] > '9') return std::nullopt;
      e = e * 10 + (text[i] - '0');
      if (e > 400) return std::nullopt;
    }
    scale += eneg ? -static_cast<int>(e) : static_cast<int>(e);
  }
  if (i != text.size()) return std::nullopt;
  BigInt num = BigInt::FromString(digits);
  BigInt pow10(1);
  for (int k = 0; k < std::abs(scale); ++k) pow10 = pow10 * BigInt(10);
  if (neg) num = -num;
  if (scale >= 0) return BigRational(num * pow10, BigInt(1)).Reduced();
  return BigRational(num, pow10).Reduced();
}

BigRational BigRational::FromRational(const Rational& r) {
  return BigRational(BigInt::FromString(r.num), BigInt::FromString(r.den));
}

BigRational BigRational::Reduced() const {
  if (num_.IsZero()) return BigRational();
  const BigInt g = BigInt::Gcd(num_, den_);
  BigInt n, d;
  BigInt::DivMod(num_, g, &n, nullptr);
  BigInt::DivMod(den_, g, &d, nullptr);
  return BigRational(n, d);
}

double BigRational::ToDouble() const {
  // Scale so that the quotient of two doubles is accurate to about 1 ulp.
  const double n = num_.ToDouble(), d = den_.ToDouble();
  if (std::isfinite(n) && std::isfinite(d) && d != 0.0) return n / d;
  BigInt q;
  BigInt::DivMod(num_.ShiftLeft(64), den_, &q, nullptr);
  return std::ldexp(q.ToDouble(), -64);
}

Rational BigRational::ToRational() const {
  const BigRational r = Reduced();
  Rational out;
  out.num = r.num_.ToString();
  out.den = r.den_.ToString();
  out.value = r.ToDouble();
  return out;
}

BigRational operator+(const BigRational& a, const BigRational& b) {
  if (a.den_ == b.den_) return BigRational(a.num_ + b.num_, a.den_);
  return BigRational(a.num_ * b.den_ + b.num_ * a.den_, a.den_ * b.den_);
}
BigRational operator-(const BigRational& a, const BigRational& b) { return a + (-b); }
BigRational operator*(const BigRational& a, const BigRational& b) {
  return BigRational(a.num_ * b.num_, a.den_ * b.den_);
}
BigRational operator/(const BigRational& a, const BigRational& b) {
  return BigRational(a.num_ * b.den_, a.den_ * b.num_);
}
BigRational BigRational::operator-() const { return BigRational(-num_, den_); }
int Compare(const BigRational& a, const BigRational& b) {
  return Compare(a.num_ * b.den_, b.num_ * a.den_);
}

}  // namespace rbs::rulebase
