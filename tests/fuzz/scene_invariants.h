#pragma once
// What a loaded Scene promises the renderer (scene/scene.h), checked after every load that did not
// throw: the glTF-loader fuzzer aborts on a broken promise, the regression tests fail on one.
#include <cmath>
#include <string>

#include "scene/scene.h"

namespace ml::fuzz {

// The first broken promise, or "" when the scene keeps them all.
inline std::string scene_invariant_violation(const Scene& scene) {
    const TriangleMesh& m = scene.mesh;
    const size_t vertices = m.positions.size();
    if (m.normals.size() != vertices || m.uvs.size() != vertices) return "per-vertex arrays differ in length";
    if (m.triangles.empty()) return "a scene without triangles loaded";
    if (m.material_ids.size() != m.triangles.size()) return "material_ids and triangles differ in length";
    for (size_t t = 0; t < m.triangles.size(); ++t) {
        for (int c = 0; c < 3; ++c)
            if (m.triangles[t][c] >= vertices) return "triangle " + std::to_string(t) + " has a vertex index out of range";
        if (m.material_ids[t] >= scene.materials.size()) return "triangle " + std::to_string(t) + " has no material";
        if (!(m.area(uint32_t(t)) > 0.0f)) return "triangle " + std::to_string(t) + " has zero area";
    }
    for (size_t v = 0; v < vertices; ++v) {
        if (!in_coordinate_range(m.positions[v])) return "vertex " + std::to_string(v) + " is beyond kMaxCoordinate";
        const float length = glm::length(m.normals[v]);
        if (!std::isfinite(length) || std::abs(length - 1.0f) > 1e-3f) return "normal " + std::to_string(v) + " is not unit";
        if (!std::isfinite(m.uvs[v].x) || !std::isfinite(m.uvs[v].y)) return "uv " + std::to_string(v) + " is not finite";
    }
    for (const Material& mat : scene.materials) {
        if (!is_finite(mat.base_color) || !is_finite(mat.emission) || !is_finite(mat.specular_color) ||
            !std::isfinite(mat.metallic) || !std::isfinite(mat.roughness) || !std::isfinite(mat.specular))
            return "material '" + mat.name + "' has a non-finite factor";
        if (mat.base_color_texture < -1 || mat.base_color_texture >= int(scene.textures.size()))
            return "material '" + mat.name + "' refers to a texture that does not exist";
    }
    for (const Texture& tex : scene.textures)
        if (tex.width <= 0 || tex.height <= 0 || tex.texels.size() != size_t(tex.width) * size_t(tex.height))
            return "a texture's texels do not match its size";
    for (const PunctualLight& l : scene.lights) {
        if (!in_coordinate_range(l.position) || !is_finite(l.intensity) || !is_finite(l.direction))
            return "light '" + l.name + "' is not finite";
        if (std::abs(glm::length(l.direction) - 1.0f) > 1e-3f) return "light '" + l.name + "' direction is not unit";
    }
    if (scene.camera) {
        const Camera& c = *scene.camera;
        if (!in_coordinate_range(c.eye) || !is_finite(c.target) || !is_finite(c.up) || !std::isfinite(c.yfov_deg))
            return "the camera is not finite";
        if (!(glm::length(c.target - c.eye) > 0.0f) || !(glm::length(glm::cross(c.target - c.eye, c.up)) > 0.0f))
            return "the camera has no view direction (target - eye is 0 or parallel to up)";
    }
    if (!is_finite(scene.bounds.lo) || !is_finite(scene.bounds.hi)) return "the bounds are not finite";
    return "";
}

}  // namespace ml::fuzz
