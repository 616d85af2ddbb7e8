#include "gl/receivers.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "gl/device.h"
#include "gl/objects.h"

namespace ml::gl {
namespace {

void pack_receivers(const GBuffer& g, GlReceiver* out) {  // g.receivers.size() of them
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
    }
}

// The texels the device's buffer textures hold.
size_t max_texels() { return size_t(std::max(0, Device::get().info().max_texture_buffer_size)); }

void check_texels(size_t texels, const std::string& what) {
    const size_t most = max_texels();
    if (texels > most)
        throw std::invalid_argument(what + " need " + std::to_string(texels) +
                                    " texels, more than the device's " + std::to_string(most) +
                                    " in a buffer texture: use a lower resolution");
}

}  // namespace

GLuint resident_receivers(const GBuffer& g, uint64_t key) {
    struct Resident {
        uint64_t key = 0;
        size_t count = 0;
        BufferObject buffer;
    };
    static Resident& resident = *new Resident();  // lives with the context
    if (key == 0 || resident.key != key || resident.count != g.receivers.size() || !resident.buffer) {
        if (g.spp != 1) throw std::invalid_argument("the GL gathers take a G-buffer of one sample per pixel");
        // Packed straight into the buffer, and into the same buffer while the size stays: a new
        // view (a camera move) costs no fresh 112-byte-per-pixel allocation, copy and page faults.
        const size_t bytes = std::max<size_t>(1, g.receivers.size()) * sizeof(GlReceiver);
        if (!resident.buffer || resident.count != g.receivers.size()) {
            resident.buffer.reset();
            GLuint id = 0;
            glCreateBuffers(1, &id);
            glNamedBufferStorage(id, GLsizeiptr(bytes), nullptr, GL_MAP_WRITE_BIT);
            resident.buffer = BufferObject(id);
        }
        resident.key = 0;
        auto* mapped = static_cast<GlReceiver*>(
            glMapNamedBufferRange(resident.buffer.id(), 0, GLsizeiptr(bytes), GL_MAP_WRITE_BIT));
        if (!mapped) throw std::runtime_error("the GL device could not map the receivers' buffer");
        pack_receivers(g, mapped);
        glUnmapNamedBuffer(resident.buffer.id());
        resident.key = key;
        resident.count = g.receivers.size();
    }
    return resident.buffer.id();
}

Texture texel_view(GLuint buffer, size_t texels, const char* what) {
    check_texels(texels, what);
    return make_buffer_texture(GL_RGBA32F, buffer);
}

Texture receiver_texels(const GBuffer& g, uint64_t key) {
    check_texels(g.receivers.size() * kTexelsPerReceiver,  // before they are uploaded
                 "the receivers (" + std::to_string(kTexelsPerReceiver) + " per pixel)");
    return make_buffer_texture(GL_RGBA32F, resident_receivers(g, key));
}

size_t max_receivers() {
    return max_texels() / kTexelsPerReceiver;
}

}  // namespace ml::gl
