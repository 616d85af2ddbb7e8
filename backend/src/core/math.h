#pragma once
// Small math vocabulary shared by the whole renderer: GLM types, constants, an orthonormal frame
// and bounding boxes. Directions in a local shading frame have the normal along +z.
#include <algorithm>
#include <cmath>
#include <limits>

#include <glm/glm.hpp>

namespace ml {

using glm::ivec2;
using glm::mat3;
using glm::mat4;
using glm::uvec2;
using glm::uvec3;
using glm::vec2;
using glm::vec3;
using glm::vec4;

inline constexpr float kPi = 3.14159265358979323846f;
inline constexpr float kTwoPi = 2.0f * kPi;
inline constexpr float kInvPi = 1.0f / kPi;
inline constexpr float kInvTwoPi = 1.0f / kTwoPi;
inline constexpr float kInvFourPi = 1.0f / (4.0f * kPi);
inline constexpr float kInfinity = std::numeric_limits<float>::infinity();

inline float luminance(vec3 c) { return glm::dot(c, vec3(0.2126f, 0.7152f, 0.0722f)); }
inline float max_component(vec3 c) { return std::max(c.x, std::max(c.y, c.z)); }
inline bool is_finite(vec3 c) { return std::isfinite(c.x) && std::isfinite(c.y) && std::isfinite(c.z); }
inline bool is_black(vec3 c) { return c.x == 0.0f && c.y == 0.0f && c.z == 0.0f; }
inline float sqr(float x) { return x * x; }
inline float safe_sqrt(float x) { return std::sqrt(std::max(0.0f, x)); }

// Orthonormal basis around a unit normal (Duff et al. 2017, "Building an Orthonormal Basis, Revisited").
struct Basis {
    vec3 t, b, n;

    static Basis from_normal(vec3 n) {
        const float sign = std::copysign(1.0f, n.z);
        const float a = -1.0f / (sign + n.z);
        const float b = n.x * n.y * a;
        return {vec3(1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x),
                vec3(b, sign + n.y * n.y * a, -n.y), n};
    }
    vec3 to_local(vec3 v) const { return {glm::dot(v, t), glm::dot(v, b), glm::dot(v, n)}; }
    vec3 to_world(vec3 v) const { return t * v.x + b * v.y + n * v.z; }
};

struct Bounds3 {
    vec3 lo{kInfinity};
    vec3 hi{-kInfinity};

    void extend(vec3 p) {
        lo = glm::min(lo, p);
        hi = glm::max(hi, p);
    }
    bool empty() const { return lo.x > hi.x || lo.y > hi.y || lo.z > hi.z; }
    vec3 center() const { return 0.5f * (lo + hi); }
    vec3 extent() const { return hi - lo; }
    float diagonal() const { return empty() ? 0.0f : glm::length(hi - lo); }
};

}  // namespace ml
