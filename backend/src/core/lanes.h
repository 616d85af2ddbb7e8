#pragma once
// W lanes of floats (and of 32-bit ints) as one value, with GCC's vector extensions, so that one
// piece of shading code compiles to scalar instructions for a single path (W = 1) and to SIMD
// instructions for a packet of paths (W = kPacketLanes): the path tracer's estimator exists once
// and gives the same bits either way (IEEE +, -, *, / and sqrt are exact per lane, and the build
// never contracts a*b+c into an FMA: backend/CMakeLists.txt).
//
// Masks are int lanes of -1 (true) or 0 (false), as vector comparisons return them; `m ? a : b`
// selects per lane. Code that must branch tests `any(m)`, which for W = 1 is an ordinary branch.
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>

#if defined(__SSE__)
#include <immintrin.h>
#endif

#include "core/math.h"

namespace ml {

// The path tracer's packets: one path per float lane of the widest vector registers the build may
// use (more lanes than registers hold spill to memory and run slower than single paths).
#if defined(__AVX512F__)
inline constexpr int kPacketLanes = 16;
#elif defined(__AVX__)
inline constexpr int kPacketLanes = 8;
#else
inline constexpr int kPacketLanes = 4;
#endif

// T in W lanes. (A vector_size typedef inside Lanes itself would not depend on W.)
template <class T, int W>
struct VectorOf {
    typedef T type __attribute__((vector_size(sizeof(T) * W)));
};

template <int W>
struct Lanes {
    using F = typename VectorOf<float, W>::type;
    using I = typename VectorOf<int32_t, W>::type;  // also the mask type

    // x in every lane (not F{} + x, which would turn -0 into +0).
    static F splat(float x) {
        F r;
        for (int k = 0; k < W; ++k) r[k] = x;
        return r;
    }
    static I splat(int32_t x) { return I{} + x; }

    // The lanes of a mask as bits, lane k at bit k: one instruction where the registers match W.
    static uint32_t bits(I m) {
#if defined(__AVX512F__)
        if constexpr (W == 16) return _mm512_test_epi32_mask(std::bit_cast<__m512i>(m), std::bit_cast<__m512i>(m));
#endif
#if defined(__AVX__)
        if constexpr (W == 8) return uint32_t(_mm256_movemask_ps(std::bit_cast<__m256>(m)));
#endif
#if defined(__SSE__)
        if constexpr (W == 4) return uint32_t(_mm_movemask_ps(std::bit_cast<__m128>(m)));
#endif
        uint32_t b = 0;
        for (int k = 0; k < W; ++k) b |= (m[k] ? 1u : 0u) << k;
        return b;
    }
    static bool any(I m) { return bits(m) != 0; }
    // fn(k) for each lane k of m, in lane order.
    template <class Fn>
    static void for_each(I m, Fn&& fn) {
        for (uint32_t b = bits(m); b; b &= b - 1) fn(std::countr_zero(b));
    }
    static I from_bits(uint32_t b) {
        I m;
        for (int k = 0; k < W; ++k) m[k] = (b >> k) & 1u ? -1 : 0;
        return m;
    }

    static F sqrt(F x) {
        F r;
        for (int k = 0; k < W; ++k) r[k] = std::sqrt(x[k]);
        return r;
    }
    static F abs(F x) { return std::bit_cast<F>(std::bit_cast<I>(x) & 0x7fffffff); }
    // x with the sign bit of s (std::copysign).
    static F copysign(F x, F s) {
        return std::bit_cast<F>((std::bit_cast<I>(x) & 0x7fffffff) | (std::bit_cast<I>(s) & int32_t(0x80000000)));
    }
    static F max(F a, F b) { return a < b ? b : a; }  // std::max, lane by lane
    static I is_finite(F x) { return (std::bit_cast<I>(x) & 0x7f800000) != 0x7f800000; }

    // base[index[k]] in lane k (every lane's index must be valid): one gather instruction where the
    // registers match W.
    static F gather(const float* base, I index) {
#if defined(__AVX512F__)
        if constexpr (W == 16)  // (the masked form: GCC 12 warns of the plain one's undefined source)
            return std::bit_cast<F>(_mm512_mask_i32gather_ps(_mm512_setzero_ps(), __mmask16(0xffff),
                                                             std::bit_cast<__m512i>(index), base, sizeof(float)));
#endif
#if defined(__AVX2__)
        if constexpr (W == 8)
            return std::bit_cast<F>(_mm256_mask_i32gather_ps(_mm256_setzero_ps(), base, std::bit_cast<__m256i>(index),
                                                             _mm256_castsi256_ps(_mm256_set1_epi32(-1)), sizeof(float)));
#endif
        F r;
        for (int k = 0; k < W; ++k) {
            float x;  // copied as bytes: base may hold 32-bit ints (gather_int, gather_field)
            std::memcpy(&x, base + index[k], sizeof x);
            r[k] = x;
        }
        return r;
    }
    // The 32-bit field at byte `offset` of structs[index[k]] in lane k, as floats.
    template <class S>
    static F gather_field(const S* structs, size_t offset, I index) {
        static_assert(sizeof(S) % sizeof(float) == 0, "a whole number of 32-bit words per struct");
        const auto* field = reinterpret_cast<const float*>(reinterpret_cast<const char*>(structs) + offset);
        return gather(field, index * int32_t(sizeof(S) / sizeof(float)));
    }
    template <class T>
    static I gather_int(const T* base, I index) {
        if constexpr (sizeof(T) == sizeof(float))
            return std::bit_cast<I>(gather(reinterpret_cast<const float*>(base), index));
        I r;
        for (int k = 0; k < W; ++k) r[k] = static_cast<int32_t>(base[index[k]]);
        return r;
    }

    // sin and cos of x, |x| <= pi/4: Taylor polynomials to x^9 and x^10, whose truncation error
    // there (< 3e-9) lies below float rounding; both agree with libm's to an ulp or two.
    static void sin_cos_quarter(F x, F& s, F& c) {
        const F x2 = x * x;
        s = x * (1.0f + x2 * (-1.0f / 6 + x2 * (1.0f / 120 + x2 * (-1.0f / 5040 + x2 * (1.0f / 362880)))));
        c = 1.0f + x2 * (-0.5f + x2 * (1.0f / 24 + x2 * (-1.0f / 720 + x2 * (1.0f / 40320 + x2 * (-1.0f / 3628800)))));
    }
};

// A 3-vector of lanes: x, y and z each hold W lanes.
template <int W>
struct Vec3Lanes {
    using L = Lanes<W>;
    using F = typename L::F;
    using I = typename L::I;
    F x{}, y{}, z{};

    static Vec3Lanes splat(vec3 v) { return {L::splat(v.x), L::splat(v.y), L::splat(v.z)}; }
    vec3 lane(int k) const { return {x[k], y[k], z[k]}; }
    void set_lane(int k, vec3 v) {
        x[k] = v.x;
        y[k] = v.y;
        z[k] = v.z;
    }
    // v[index[k]] in lane k.
    static Vec3Lanes gather(const vec3* v, I index) {
        static_assert(sizeof(vec3) == 3 * sizeof(float));
        const float* x = &v->x;
        const I at = index * 3;
        return {L::gather(x, at), L::gather(x + 1, at), L::gather(x + 2, at)};
    }

    friend Vec3Lanes operator+(Vec3Lanes a, Vec3Lanes b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
    friend Vec3Lanes operator-(Vec3Lanes a, Vec3Lanes b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
    friend Vec3Lanes operator-(Vec3Lanes a) { return {-a.x, -a.y, -a.z}; }
    friend Vec3Lanes operator*(Vec3Lanes a, Vec3Lanes b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
    friend Vec3Lanes operator*(Vec3Lanes a, F s) { return {a.x * s, a.y * s, a.z * s}; }
    friend Vec3Lanes operator*(F s, Vec3Lanes a) { return {s * a.x, s * a.y, s * a.z}; }
    friend Vec3Lanes operator/(Vec3Lanes a, F s) { return {a.x / s, a.y / s, a.z / s}; }
    friend F dot(Vec3Lanes a, Vec3Lanes b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
    friend Vec3Lanes cross(Vec3Lanes a, Vec3Lanes b) {
        return {a.y * b.z - b.y * a.z, a.z * b.x - b.z * a.x, a.x * b.y - b.x * a.y};
    }
    friend Vec3Lanes select(I m, Vec3Lanes a, Vec3Lanes b) { return {m ? a.x : b.x, m ? a.y : b.y, m ? a.z : b.z}; }
    friend F max_component(Vec3Lanes a) { return L::max(a.x, L::max(a.y, a.z)); }
    friend I is_black(Vec3Lanes a) { return (a.x == 0.0f) & (a.y == 0.0f) & (a.z == 0.0f); }
    friend I is_finite(Vec3Lanes a) { return L::is_finite(a.x) & L::is_finite(a.y) & L::is_finite(a.z); }
};

// The orthonormal frame of math.h's Basis, lane by lane.
template <int W>
struct BasisLanes {
    using V = Vec3Lanes<W>;
    using L = Lanes<W>;
    V t, b, n;

    static BasisLanes from_normal(V n) {
        const typename L::F sign = L::copysign(L::splat(1.0f), n.z);
        const typename L::F a = -1.0f / (sign + n.z);
        const typename L::F b = n.x * n.y * a;
        return {{1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x}, {b, sign + n.y * n.y * a, -n.y}, n};
    }
    V to_local(V v) const { return {dot(v, t), dot(v, b), dot(v, n)}; }
    V to_world(V v) const { return t * v.x + b * v.y + n * v.z; }
};

}  // namespace ml
