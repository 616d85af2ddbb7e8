#pragma once
// The 2D domain of Incremental Instant Radiosity (Laine et al. 2007; the lecture's slide "2D Domain
// for VPLs"): for a 180-degree cosine-falloff spot light, a direction w = (wx, wy, wz) in the spot's
// frame (wz along the axis) maps to the point (wx, wy) of the unit disc, and back by
// wz = sqrt(1 - wx^2 - wy^2). This is the Nusselt analog: cos(theta) dw = du dv, so the projected
// solid angle of a set of directions is the area of its image in the disc, and a uniform density in
// the disc (1 / pi) is the cosine-weighted density of directions, p(w) = cos(theta) / pi: exactly the
// spot's emission I(w) = I0 max(0, cos theta).
#include "core/math.h"

namespace ml {

// The frame of a spot light: its position and an orthonormal basis with `n` along the axis.
struct SpotPose {
    vec3 position{0.0f};
    Basis frame = Basis::from_normal(vec3(0.0f, 0.0f, 1.0f));

    static SpotPose make(vec3 position, vec3 axis) { return {position, Basis::from_normal(glm::normalize(axis))}; }
    vec3 axis() const { return frame.n; }
    bool operator==(const SpotPose& o) const {
        return position == o.position && frame.t == o.frame.t && frame.b == o.frame.b && frame.n == o.frame.n;
    }
};

// A unit direction in world space to its disc point (the local x and y in the spot's frame).
// `cos_theta` receives the local z: <= 0 means behind the spot (outside its hemisphere).
inline vec2 direction_to_disc(const Basis& frame, vec3 w, float* cos_theta = nullptr) {
    const vec3 local = frame.to_local(w);
    if (cos_theta) *cos_theta = local.z;
    return {local.x, local.y};
}

// A disc point to its world direction in the spot's hemisphere. Points on or (by round-off) just
// outside the rim give the grazing direction of their angle, never a NaN.
inline vec3 disc_to_direction(const Basis& frame, vec2 p) {
    const float r2 = glm::dot(p, p);
    vec2 q = p;
    if (r2 > 1.0f) q = p / std::sqrt(r2);
    const float z = safe_sqrt(1.0f - glm::dot(q, q));
    return glm::normalize(frame.to_world(vec3(q.x, q.y, z)));
}

// The density of directions that a uniform disc point maps to: cos(theta) / pi per steradian (the
// Jacobian of the Nusselt map is cos theta).
inline float nusselt_direction_pdf(float cos_theta) { return cos_theta > 0.0f ? cos_theta * kInvPi : 0.0f; }

}  // namespace ml
