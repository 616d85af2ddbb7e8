#include "incremental/spot_path.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace ml {

SceneSpot scene_spot(const Scene& scene) {
    for (const PunctualLight& l : scene.lights)
        if (l.type == PunctualLight::Type::spot)
            return {SpotPose::make(l.position, l.direction), l.intensity,
                    "spot \"" + l.name + "\"" +
                        (l.falloff == PunctualLight::Falloff::cosine ? "" : " (its cone read as the cosine spot)")};
    for (const PunctualLight& l : scene.lights)
        if (l.type == PunctualLight::Type::point)
            return {SpotPose::make(l.position, vec3(0, -1, 0)), l.intensity,
                    "point light \"" + l.name + "\" aimed down"};

    // Area lights: total power Phi = sum pi L A (both sides if double-sided); a cosine spot of
    // power Phi has I0 = Phi / pi.
    const TriangleMesh& mesh = scene.mesh;
    vec3 power(0.0f), centre(0.0f), normal(0.0f);
    float weight = 0.0f;
    for (uint32_t t = 0; t < mesh.triangle_count(); ++t) {
        const Material& m = scene.materials[mesh.material_ids[t]];
        if (!m.is_emissive()) continue;
        const float area = mesh.area(t);
        const vec3 p = kPi * m.emission * area * (m.double_sided ? 2.0f : 1.0f);
        const float w = luminance(p);
        const uvec3 tri = mesh.triangles[t];
        centre += w * (mesh.positions[tri.x] + mesh.positions[tri.y] + mesh.positions[tri.z]) / 3.0f;
        if (!m.double_sided) normal += w * mesh.geometric_normal(t);
        power += p;
        weight += w;
    }
    const float diagonal = std::max(scene.bounds.diagonal(), 1e-6f);
    if (weight > 0.0f) {
        const vec3 axis = glm::length(normal) > 1e-3f * weight ? glm::normalize(normal) : vec3(0, -1, 0);
        // a little off the emitter, so that the spot's rays do not start on its own triangles
        return {SpotPose::make(centre / weight + axis * (1e-4f * diagonal), axis), power / kPi,
                "the area lights as one cosine spot of their power"};
    }
    const vec3 top = scene.bounds.empty() ? vec3(0, 1, 0)
                                          : vec3(scene.bounds.center().x, scene.bounds.hi.y - 0.05f * diagonal,
                                                 scene.bounds.center().z);
    return {SpotPose::make(top, vec3(0, -1, 0)), vec3(0.0f), "no light in the scene: a black spot"};
}

SpotPathKind parse_spot_path(const std::string& name) {
    if (name == "orbit") return SpotPathKind::orbit;
    if (name == "swing") return SpotPathKind::swing;
    if (name == "static") return SpotPathKind::fixed;
    throw std::invalid_argument("unknown spot path \"" + name + "\"");
}

SpotPose spot_pose(const SceneSpot& spot, const SpotPath& path, float scene_diagonal, uint32_t frame) {
    if (path.hold > 0) frame = std::min(frame, path.hold);
    const double phase = 2.0 * 3.14159265358979323846 * std::fmod(double(frame), path.period) / path.period;
    const Basis& f = spot.pose.frame;
    SpotPose pose = spot.pose;
    switch (path.kind) {
        case SpotPathKind::fixed: break;
        case SpotPathKind::orbit: {
            // The circle through the scene's pose (at phase 0), centred R along -t from it.
            const float r = path.radius * scene_diagonal;
            const float c = float(std::cos(phase)), s = float(std::sin(phase));
            pose.position = spot.pose.position + r * ((c - 1.0f) * f.t + s * f.b);
            break;
        }
        case SpotPathKind::swing: {
            // A rotation of the whole frame about t: the disc turns with the spot, without the jumps
            // a frame rebuilt from the axis alone would have.
            const float a = float(glm::radians(double(path.swing_deg)) * std::sin(phase));
            const float c = std::cos(a), s = std::sin(a);
            pose.frame.n = glm::normalize(c * f.n + s * f.b);
            pose.frame.b = glm::normalize(c * f.b - s * f.n);
            pose.frame.t = f.t;
            break;
        }
    }
    return pose;
}

PunctualLight spot_light(const SpotPose& pose, vec3 intensity) {
    PunctualLight l;
    l.type = PunctualLight::Type::spot;
    l.name = "iir spot";
    l.position = pose.position;
    l.direction = pose.axis();
    l.intensity = intensity;
    l.inner_cone = 0.0f;
    l.outer_cone = kPi / 2.0f;
    l.falloff = PunctualLight::Falloff::cosine;
    return l;
}

}  // namespace ml
