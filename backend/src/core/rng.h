#pragma once
// Random numbers. PCG32 (O'Neill 2014) seeded by hashing (seed, pixel, sample), so every sample's
// stream depends only on its own indices: images are bit-identical at any thread count.
#include <cstdint>

#include "core/lanes.h"
#include "core/math.h"

namespace ml {

// SplitMix64 finaliser: a cheap, well-mixed 64-bit hash.
inline uint64_t mix64(uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

inline uint64_t hash_combine(uint64_t a, uint64_t b) { return mix64(a ^ (mix64(b) + 0x632BE59BD9B4E019ull)); }

class Rng {
public:
    explicit Rng(uint64_t seed = 0, uint64_t stream = 0) {
        state_ = 0;
        inc_ = (mix64(stream) << 1u) | 1u;
        next_u32();
        state_ += mix64(seed);
        next_u32();
    }

    uint32_t next_u32() {
        const uint64_t old = state_;
        state_ = old * 6364136223846793005ull + inc_;
        const auto xorshifted = static_cast<uint32_t>(((old >> 18u) ^ old) >> 27u);
        const auto rot = static_cast<uint32_t>(old >> 59u);
        return (xorshifted >> rot) | (xorshifted << ((~rot + 1u) & 31u));
    }

    // Uniform in [0, 1): 24 random mantissa bits, never 1.
    float uniform() { return static_cast<float>(next_u32() >> 8) * 0x1p-24f; }
    vec2 uniform2() {
        const float a = uniform();
        return {a, uniform()};
    }

private:
    template <int W>
    friend struct RngLanes;
    uint64_t state_;
    uint64_t inc_;
};

// W generators, one per lane, advanced together: lane k draws exactly the numbers its Rng would.
template <int W>
struct RngLanes {
    using L = Lanes<W>;
    using U64 = typename VectorOf<uint64_t, W>::type;
    using U32 = typename VectorOf<uint32_t, W>::type;
    U64 state{}, inc{};

    void load(int k, const Rng& rng) {
        state[k] = rng.state_;
        inc[k] = rng.inc_;
    }
    void store(int k, Rng& rng) const { rng.state_ = state[k]; }

    // Rng::uniform in the lanes of `m`; the others neither draw nor move.
    typename L::F uniform(typename L::I m) {
        const U64 old = state;
        const U64 moved = old * 6364136223846793005ull + inc;
        state = __builtin_convertvector(m, typename VectorOf<int64_t, W>::type) ? moved : old;
        const U32 xorshifted = __builtin_convertvector(((old >> 18u) ^ old) >> 27u, U32);
        const U32 rot = __builtin_convertvector(old >> 59u, U32);
        const U32 bits = (xorshifted >> rot) | (xorshifted << ((~rot + 1u) & 31u));
        return __builtin_convertvector(bits >> 8u, typename L::F) * 0x1p-24f;
    }
};

}  // namespace ml
