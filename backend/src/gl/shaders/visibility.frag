#version 450 core
in vec2 barycentric;
layout(location = 0) out uvec4 hit;  // triangle + 1 (0: nothing), u and v as float bits

void main() {
    hit = uvec4(uint(gl_PrimitiveID) + 1u, floatBitsToUint(barycentric.x), floatBitsToUint(barycentric.y), 0u);
}
