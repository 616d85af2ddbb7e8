#pragma once
// Owning handles for GL objects (GL thread only). Move-only; a zero name owns nothing.
#include <utility>

#include "gl/gl.h"

namespace ml::gl {

template <void (*Delete)(GLsizei, const GLuint*)>
class Handle {
public:
    Handle() = default;
    explicit Handle(GLuint id) : id_(id) {}
    Handle(Handle&& o) noexcept : id_(std::exchange(o.id_, 0)) {}
    Handle& operator=(Handle&& o) noexcept {
        if (this != &o) {
            reset();
            id_ = std::exchange(o.id_, 0);
        }
        return *this;
    }
    Handle(const Handle&) = delete;
    Handle& operator=(const Handle&) = delete;
    ~Handle() { reset(); }

    GLuint id() const { return id_; }
    explicit operator bool() const { return id_ != 0; }
    void reset() {
        if (id_) Delete(1, &id_);
        id_ = 0;
    }

private:
    GLuint id_ = 0;
};

inline void delete_buffers(GLsizei n, const GLuint* ids) { glDeleteBuffers(n, ids); }
inline void delete_textures(GLsizei n, const GLuint* ids) { glDeleteTextures(n, ids); }
inline void delete_framebuffers(GLsizei n, const GLuint* ids) { glDeleteFramebuffers(n, ids); }
inline void delete_vertex_arrays(GLsizei n, const GLuint* ids) { glDeleteVertexArrays(n, ids); }

using BufferObject = Handle<delete_buffers>;
using Texture = Handle<delete_textures>;
using Framebuffer = Handle<delete_framebuffers>;
using VertexArray = Handle<delete_vertex_arrays>;

// A buffer holding `bytes` of `data` (immutable storage; readable back when `readable`).
inline BufferObject make_buffer(const void* data, size_t bytes, bool readable = false) {
    GLuint id = 0;
    glCreateBuffers(1, &id);
    // An empty buffer still needs storage to bind as an SSBO.
    glNamedBufferStorage(id, bytes > 0 ? GLsizeiptr(bytes) : 16, bytes > 0 ? data : nullptr,
                         readable ? GL_MAP_READ_BIT : 0);
    return BufferObject(id);
}

inline Texture make_texture_2d(GLenum internal_format, int width, int height) {
    GLuint id = 0;
    glCreateTextures(GL_TEXTURE_2D, 1, &id);
    glTextureStorage2D(id, 1, internal_format, width, height);
    glTextureParameteri(id, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTextureParameteri(id, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    glTextureParameteri(id, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTextureParameteri(id, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    return Texture(id);
}

// A buffer texture over `buffer`, read by texelFetch on a samplerBuffer (gl/receivers.h texel_view
// checks its size).
inline Texture make_buffer_texture(GLenum internal_format, GLuint buffer) {
    GLuint id = 0;
    glCreateTextures(GL_TEXTURE_BUFFER, 1, &id);
    glTextureBuffer(id, internal_format, buffer);
    return Texture(id);
}

// A framebuffer with one colour attachment and a depth attachment; throws when incomplete.
Framebuffer make_framebuffer(GLuint color, GLuint depth, const char* what);

}  // namespace ml::gl
