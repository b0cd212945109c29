// Deterministic random numbers. PCG32 (O'Neill 2014) for sequential streams, plus a stateless
// hash so that each pixel/sample/strand owns its stream: results depend on the seed only, never
// on the thread count or the scheduling order.
#pragma once

#include <cmath>
#include <cstdint>

namespace groomlight {

/// SplitMix64 finaliser: a good 64-bit mixing function for counter-based seeding.
inline uint64_t MixBits(uint64_t v) {
    v ^= v >> 31;
    v *= 0x7fb5d329728ea185ULL;
    v ^= v >> 27;
    v *= 0x81dadef4bc2dd44dULL;
    v ^= v >> 33;
    return v;
}

inline uint64_t HashCombine(uint64_t a, uint64_t b) { return MixBits(a ^ MixBits(b + 0x9e3779b97f4a7c15ULL)); }

class Pcg32 {
public:
    Pcg32() { Seed(0x853c49e6748fea9bULL, 0xda3e39cb94b95bdbULL); }
    Pcg32(uint64_t seed, uint64_t stream = 0) { Seed(seed, stream); }

    void Seed(uint64_t seed, uint64_t stream) {
        state_ = 0u;
        inc_ = (stream << 1u) | 1u;
        NextU32();
        state_ += seed;
        NextU32();
    }

    uint32_t NextU32() {
        uint64_t old = state_;
        state_ = old * 0x5851f42d4c957f2dULL + inc_;
        auto xorshifted = static_cast<uint32_t>(((old >> 18u) ^ old) >> 27u);
        auto rot = static_cast<uint32_t>(old >> 59u);
        return (xorshifted >> rot) | (xorshifted << ((~rot + 1u) & 31));
    }

    /// Uniform in [0, 1), never 1.
    float NextFloat() { return static_cast<float>(NextU32() >> 8) * 0x1p-24f; }
    double NextDouble() {
        uint64_t hi = NextU32(), lo = NextU32();
        return static_cast<double>(((hi << 32) | lo) >> 11) * 0x1p-53;
    }
    /// Uniform integer in [0, bound) without modulo bias.
    uint32_t NextBounded(uint32_t bound) {
        uint32_t threshold = (~bound + 1u) % bound;
        for (;;) {
            uint32_t r = NextU32();
            if (r >= threshold) return r % bound;
        }
    }

    /// Standard normal deviate (Box-Muller; consumes two doubles).
    double NextGaussian() {
        double u1 = 1.0 - NextDouble(), u2 = NextDouble();  // u1 in (0, 1]: log is finite
        return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
    }

    uint64_t state() const { return state_; }
    uint64_t increment() const { return inc_; }
    void Restore(uint64_t state, uint64_t inc) {
        state_ = state;
        inc_ = inc;
    }

private:
    uint64_t state_ = 0, inc_ = 1;
};

}  // namespace groomlight
