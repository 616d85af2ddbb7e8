#include "gl/receivers.h"

#include <stdexcept>

namespace ml::gl {

std::vector<GlReceiver> pack_receivers(const GBuffer& g) {
    if (g.spp != 1) throw std::invalid_argument("the GL gathers take a G-buffer of one sample per pixel");
    std::vector<GlReceiver> out(g.receivers.size());
    for (size_t i = 0; i < g.receivers.size(); ++i) {
        const Receiver& r = g.receivers[i];
        GlReceiver& o = out[i];
        float exponent = -1.0f;
        vec3 ks(0.0f), wo(0.0f);
        if (r.glossy != Receiver::kNone) {
            const ReceiverGlossy& rg = g.glossy[r.glossy];
            const BsdfParams p = Bsdf(rg.params).params();  // as the CPU evaluates it (clamped)
            exponent = p.exponent;
            ks = p.specular;
            wo = rg.frame.to_world(rg.wo_local);
        }
        put(o.position, r.position, float(r.segments));
        put(o.ng, r.ng, exponent);
        put(o.ns, r.ns);
        put(o.diffuse, r.diffuse);
        put(o.specular, ks);
        put(o.wo, wo);
        put(o.weight, r.weight);
    }
    return out;
}

}  // namespace ml::gl
