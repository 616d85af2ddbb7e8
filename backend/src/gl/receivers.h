#pragma once
// The receivers of a spp-1 G-buffer (cpu/vpl_gather.h) as the GL gathers read them: shaders/
// vpl_common.glsl's `Receiver`, std430, vec4s only.
#include <vector>

#include "cpu/vpl_gather.h"

namespace ml::gl {

struct alignas(16) GlReceiver {
    float position[4], ng[4], ns[4], diffuse[4], specular[4], wo[4], weight[4];
};

std::vector<GlReceiver> pack_receivers(const GBuffer& gbuffer);

inline void put(float (&dst)[4], vec3 v, float w = 0.0f) {
    dst[0] = v.x;
    dst[1] = v.y;
    dst[2] = v.z;
    dst[3] = w;
}

}  // namespace ml::gl
