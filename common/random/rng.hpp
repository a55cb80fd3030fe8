// Rng: a small, fully specified pseudo-random generator (xoshiro256** seeded by splitmix64) with
// its own uniform and normal draws, so that the same seed gives the same episode bit for bit on
// every compiler and standard library (std::normal_distribution is implementation-defined).
// Normals come from a ziggurat (Marsaglia & Tsang 2000) whose tables are computed at compile time
// with +, -, *, / only, so they are the same bits everywhere; libm is called only off the common
// path (about 1 draw in 100). Not thread-safe: give every thread, episode and role its own Rng
// (see derive_seed).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>

namespace activesense {

inline std::uint64_t splitmix64(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

// A seed for stream `stream` of item `index` under `seed`: episode i of an experiment, and within
// it the world, filter and policy streams, never share random numbers.
inline std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t index,
                                 std::uint64_t stream = 0) {
  std::uint64_t s = seed ^ (0xD1B54A32D192ED03ULL * (index + 1));
  std::uint64_t a = splitmix64(s);
  s = a ^ (0x8CB92BA72F3D8DD7ULL * (stream + 1));
  return splitmix64(s);
}

// The standard normal ziggurat: kLayers strips of equal area under f(x) = exp(-x²/2), x ≥ 0.
// Strip i ≥ 1 is the rectangle [0, x[i]] × [f[i], f[i+1]], with x[kLayers] = 0 and f = 1 there;
// strip 0 is [0, r] × [0, f(r)] with the tail beyond r = x[1], drawn as the rectangle
// [0, x[0]] × [0, f(r)] of the same area. Built by the recurrence f[i+1] = f[i] + v / x[i] from
// Marsaglia and Tsang's r for 256 strips; the area v = r f(r) + ∫_r^∞ f. What a draw does with
// these is in Rng::normal.
namespace ziggurat {

inline constexpr int kLayers = 256;
inline constexpr double kR = 3.6541528853610088;  // Marsaglia & Tsang (2000), 256 strips
inline constexpr double kLn2 = 0x1.62e42fefa39efp-1;

// exp, log and sqrt for the tables at compile time, good to a few ulps on the ranges used here
// (f's arguments in [-7, 0], logs of (0, 1]); constant evaluation does not contract a*b+c.
constexpr double exp_ct(double x) {
  int k = 0;
  while (x < -0.5 * kLn2) {
    x += kLn2;  // x = x' + k ln 2 with |x'| <= ln 2 / 2; ln 2 rounds within 1e-16 relative
    --k;
  }
  while (x > 0.5 * kLn2) {
    x -= kLn2;
    ++k;
  }
  double term = 1.0, sum = 1.0;
  for (int n = 1; n < 30; ++n) {
    term *= x / n;
    sum += term;
  }
  for (; k < 0; ++k) sum *= 0.5;
  for (; k > 0; --k) sum *= 2.0;
  return sum;
}

constexpr double log_ct(double y) {
  // y = m 2^e with m in [1/√2, √2): log y = e ln 2 + 2 atanh((m - 1) / (m + 1)).
  int e = 0;
  while (y < 0.70710678118654752) {
    y *= 2.0;
    --e;
  }
  while (y >= 1.4142135623730950) {
    y *= 0.5;
    ++e;
  }
  const double t = (y - 1.0) / (y + 1.0), t2 = t * t;
  double term = t, sum = 0.0;
  for (int n = 1; n < 80; n += 2) {
    sum += term / n;
    term *= t2;
  }
  return e * kLn2 + 2.0 * sum;
}

constexpr double sqrt_ct(double x) {
  if (x <= 0.0) return 0.0;
  double g = x > 1.0 ? x : 1.0;
  for (int i = 0; i < 200; ++i) {
    const double next = 0.5 * (g + x / g);
    if (next == g) break;
    g = next;
  }
  return g;
}

// ∫_r^∞ exp(-x²/2) dx = f(r) R(r), Mills' ratio R by its continued fraction
// 1 / (r + 1 / (r + 2 / (r + 3 / ...))), evaluated from the back (converges fast for r > 3).
constexpr double tail_area_ct(double r) {
  double cf = r;
  for (int n = 300; n >= 1; --n) cf = r + n / cf;
  return exp_ct(-0.5 * r * r) / cf;
}

struct Tables {
  double x[kLayers + 1] = {};   // strip widths; x[0] the base strip's pseudo-width
  double f[kLayers + 1] = {};   // f(x[i]); f[0] = f(r) too (the base strip's top is f(r))
  double scale[kLayers] = {};   // x[i] · 2⁻⁵³: a 53-bit integer times this is x in [0, x[i])
  double area = 0.0;            // v, each strip's
  double top_strip_area = 0.0;  // the last strip's, from the recurrence: v if r closes it
};

constexpr Tables build() {
  Tables t;
  const double fr = exp_ct(-0.5 * kR * kR);
  t.area = kR * fr + tail_area_ct(kR);
  t.x[0] = t.area / fr;
  t.f[0] = fr;
  t.x[1] = kR;
  t.f[1] = fr;
  for (int i = 1; i < kLayers - 1; ++i) {
    t.f[i + 1] = t.f[i] + t.area / t.x[i];
    t.x[i + 1] = sqrt_ct(-2.0 * log_ct(t.f[i + 1]));
  }
  t.x[kLayers] = 0.0;
  t.f[kLayers] = 1.0;
  t.top_strip_area = t.x[kLayers - 1] * (1.0 - t.f[kLayers - 1]);
  for (int i = 0; i < kLayers; ++i) t.scale[i] = t.x[i] * 0x1.0p-53;
  return t;
}

inline constexpr Tables kTables = build();

}  // namespace ziggurat

class Rng {
 public:
  explicit Rng(std::uint64_t seed = 1) {
    std::uint64_t s = seed;
    for (auto& w : state_) w = splitmix64(s);
  }

  // The generator at a raw xoshiro256** state (not all zero), as the reference implementation takes
  // it: how its published outputs are checked (tests/random).
  static Rng from_state(const std::array<std::uint64_t, 4>& state) {
    Rng r;
    for (int i = 0; i < 4; ++i) r.state_[i] = state[i];
    return r;
  }

  std::uint64_t next_u64() {
    const std::uint64_t result = rotl(state_[1] * 5, 7) * 9;
    const std::uint64_t t = state_[1] << 17;
    state_[2] ^= state_[0];
    state_[3] ^= state_[1];
    state_[1] ^= state_[2];
    state_[0] ^= state_[3];
    state_[2] ^= t;
    state_[3] = rotl(state_[3], 45);
    return result;
  }

  // Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Uniform integer in [0, n).
  std::uint32_t below(std::uint32_t n) {
    return static_cast<std::uint32_t>((static_cast<unsigned __int128>(next_u64()) * n) >> 64);
  }
  bool bernoulli(double p) { return uniform() < p; }

  // Standard normal by the ziggurat above. One 64-bit output gives the strip (low 8 bits), the
  // sign (bit 8) and a 53-bit position j (top bits): x = j · x[i] · 2⁻⁵³. Inside the next strip's
  // width the point is under the curve (about 99 % of draws); otherwise the base strip draws from
  // the tail beyond r (Marsaglia 1964: r + a with a = -ln(u₁)/r, kept if -2 ln(u₂) > a²), and any
  // other strip tests a uniform height in its band against f(x), starting over if above it.
  double normal() {
    const auto& z = ziggurat::kTables;
    for (;;) {
      const std::uint64_t bits = next_u64();
      const int i = static_cast<int>(bits & 0xFF);
      const bool negative = (bits & 0x100) != 0;
      const double x = static_cast<double>(bits >> 11) * z.scale[i];
      if (x < z.x[i + 1]) return negative ? -x : x;
      if (i == 0) {
        double a = 0.0, b = 0.0;
        do {
          // 1 - u is in (0, 1] and exact for a 53-bit u: no log(0).
          a = -std::log(1.0 - uniform()) / ziggurat::kR;
          b = -std::log(1.0 - uniform());
        } while (b + b <= a * a);
        return negative ? -(ziggurat::kR + a) : ziggurat::kR + a;
      }
      const double y = z.f[i] + uniform() * (z.f[i + 1] - z.f[i]);
      if (y < std::exp(-0.5 * x * x)) return negative ? -x : x;
    }
  }
  double normal(double mean, double sd) { return mean + sd * normal(); }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t state_[4];
};

}  // namespace activesense
