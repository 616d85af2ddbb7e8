// The receivers (vpl_common.glsl's Receiver, gl/receivers.h packs them) as a buffer texture of six
// RGBA32F texels each, on texture unit 1. On a CPU driver a texel fetch is a vector gather, where a
// storage-buffer load at a per-invocation index is a bounds-checked scalar load per lane and
// component. The fields a caller leaves unread are never fetched.
layout(binding = 1) uniform samplerBuffer receiver_texels;

Receiver receiver(int i) {
    Receiver r;
    r.position = texelFetch(receiver_texels, 6 * i);
    r.ng = texelFetch(receiver_texels, 6 * i + 1);
    r.ns = texelFetch(receiver_texels, 6 * i + 2);
    r.diffuse = texelFetch(receiver_texels, 6 * i + 3);
    r.specular = texelFetch(receiver_texels, 6 * i + 4);
    r.wo = texelFetch(receiver_texels, 6 * i + 5);
    return r;
}
