#include "lights/light_sampler.h"

#include <stdexcept>

namespace ml {
namespace {

float channel_average(vec3 c) { return (c.x + c.y + c.z) * (1.0f / 3.0f); }

}  // namespace

float LightSampler::spot_power_factor(const PunctualLight& light) const {
    if (light.type == PunctualLight::Type::point) return 4.0f * kPi;
    if (light.falloff == PunctualLight::Falloff::cosine) return kPi;  // integral of cos over the hemisphere
    // 2 pi * integral of the profile over cos(theta) in [cos(outer), 1], midpoint rule.
    const float lo = std::cos(std::min(light.outer_cone, kPi / 2.0f));
    constexpr int kSteps = 1024;
    double sum = 0.0;
    for (int i = 0; i < kSteps; ++i) sum += light.spot_profile(lo + (1.0f - lo) * (i + 0.5f) / kSteps);
    return static_cast<float>(kTwoPi * sum * (1.0f - lo) / kSteps);
}

LightSampler::LightSampler(const Scene& scene) : scene_(scene) {
    const TriangleMesh& mesh = scene.mesh;
    scene_center_ = scene.bounds.empty() ? vec3(0.0f) : scene.bounds.center();
    scene_radius_ = std::max(0.5f * scene.bounds.diagonal(), 1e-6f);
    entry_of_triangle_.assign(mesh.triangle_count(), -1);
    for (uint32_t t = 0; t < mesh.triangle_count(); ++t) {
        const Material& m = scene.materials[mesh.material_ids[t]];
        if (!m.is_emissive()) continue;
        const float sides = m.double_sided ? 2.0f : 1.0f;
        const float area = mesh.area(t);
        const float power = kPi * channel_average(m.emission) * area * sides;
        if (!(power > 0.0f)) continue;
        entry_of_triangle_[t] = static_cast<int32_t>(entries_.size());
        entries_.push_back({Entry::Kind::triangle, t, power, area, mesh.geometric_normal(t), mesh.triangles[t],
                            m.emission, m.double_sided ? 0 : -1});
    }
    for (uint32_t i = 0; i < scene.lights.size(); ++i) {
        const PunctualLight& light = scene.lights[i];
        const float strength = channel_average(light.intensity);
        const float power = light.type == PunctualLight::Type::directional
                                ? strength * kPi * sqr(scene_radius_)
                                : strength * spot_power_factor(light);
        if (power > 0.0f && std::isfinite(power)) entries_.push_back({Entry::Kind::punctual, i, power});
    }
    if (entries_.empty()) return;
    std::vector<float> weights;
    weights.reserve(entries_.size());
    for (const Entry& e : entries_) {
        weights.push_back(e.power);
        total_power_ += e.power;
    }
    table_ = AliasTable(weights);
}

std::optional<LightSampler::DirectSample> LightSampler::sample_direct(vec3 x, float u_select, vec2 u) const {
    using L = Lanes<1>;
    const DirectLanes<1> s = sample_direct<1>(Vec3Lanes<1>::splat(x), L::F{u_select}, L::F{u.x}, L::F{u.y}, L::splat(-1));
    if (!s.valid[0]) return std::nullopt;
    return s.lane(0);
}

std::optional<LightSampler::DirectSample> LightSampler::sample_punctual(const PunctualLight& light, vec3 x,
                                                                         float pmf) const {
    DirectSample s;
    s.light_normal = vec3(0.0f);
    s.pdf = pmf;
    s.delta = true;
    if (light.type == PunctualLight::Type::directional) {
        s.wi = -light.direction;
        s.distance = kInfinity;
        s.radiance = light.intensity;
        return s;
    }
    const vec3 to_light = light.position - x;
    const float d2 = glm::dot(to_light, to_light);
    if (!(d2 > 0.0f)) return std::nullopt;
    s.distance = std::sqrt(d2);
    s.wi = to_light / s.distance;
    const float profile = light.type == PunctualLight::Type::spot ? light.spot_profile(-glm::dot(s.wi, light.direction)) : 1.0f;
    if (!(profile > 0.0f)) return std::nullopt;
    s.radiance = light.intensity * (profile / d2);
    return s;
}

float LightSampler::pdf_direct(vec3 x, uint32_t triangle, vec3 y, vec3 ny) const {
    const int32_t entry = entry_of_triangle_[triangle];
    if (entry < 0) return 0.0f;
    const vec3 to_light = y - x;
    const float d2 = glm::dot(to_light, to_light);
    const float cos_light = std::abs(glm::dot(ny, to_light)) / std::sqrt(d2);
    if (!(cos_light > 0.0f)) return 0.0f;
    return table_.pmf(entry) / entries_[entry].area * d2 / cos_light;
}

std::optional<LightSampler::EmissionSample> LightSampler::sample_emission(float u_select, vec2 u_position,
                                                                           vec2 u_direction) const {
    if (table_.empty()) return std::nullopt;
    const auto [index, pmf] = table_.sample(u_select);
    const Entry& entry = entries_[index];
    EmissionSample s;
    s.light = index;
    if (entry.kind == Entry::Kind::triangle) {
        const TriangleMesh& mesh = scene_.mesh;
        const Material& m = scene_.materials[mesh.material_ids[entry.index]];
        float sides = 1.0f;
        vec3 n = entry.normal;
        if (m.double_sided) {
            // Reuse the first direction number to pick the side, keeping it uniform in [0, 1).
            sides = 2.0f;
            u_direction.x *= 2.0f;
            if (u_direction.x >= 1.0f) {
                u_direction.x -= 1.0f;
                n = -n;
            }
        }
        const Lanes<1>::I corner[3] = {{int32_t(entry.corners.x)}, {int32_t(entry.corners.y)}, {int32_t(entry.corners.z)}};
        s.position = points_on_triangles<1>(corner, Lanes<1>::F{u_position.x}, Lanes<1>::F{u_position.y}).lane(0);
        s.normal = n;
        s.direction = Basis::from_normal(n).to_world(sample_cosine_hemisphere(u_direction));
        // Le cos / ((1/A) (cos/pi) (1/sides) pmf)
        s.flux = m.emission * (kPi * entry.area * sides / pmf);
        s.on_surface = true;
        return s;
    }
    const PunctualLight& light = scene_.lights[entry.index];
    s.normal = vec3(0.0f);
    s.on_surface = false;
    switch (light.type) {
        case PunctualLight::Type::point:
            s.position = light.position;
            s.direction = sample_uniform_sphere(u_direction);
            s.flux = light.intensity * (4.0f * kPi / pmf);
            return s;
        case PunctualLight::Type::spot: {
            s.position = light.position;
            const Basis frame = Basis::from_normal(light.direction);
            if (light.falloff == PunctualLight::Falloff::cosine) {
                s.direction = frame.to_world(sample_cosine_hemisphere(u_direction));
                s.flux = light.intensity * (kPi / pmf);  // I cos / (cos / pi)
                return s;
            }
            const float cos_max = std::cos(std::min(light.outer_cone, kPi / 2.0f));
            const vec3 local = sample_uniform_cone(u_direction, cos_max);
            s.direction = frame.to_world(local);
            s.flux = light.intensity * (light.spot_profile(local.z) / (pdf_uniform_cone(cos_max) * pmf));
            return s;
        }
        case PunctualLight::Type::directional: {
            // A disc of the scene's bounding radius, perpendicular to the light, outside the scene.
            const Basis frame = Basis::from_normal(light.direction);
            const vec2 d = sample_disk_concentric(u_position) * scene_radius_;
            s.position = scene_center_ - light.direction * (2.0f * scene_radius_) + frame.t * d.x + frame.b * d.y;
            s.direction = light.direction;
            s.flux = light.intensity * (kPi * sqr(scene_radius_) / pmf);  // E / (1 / (pi R^2))
            return s;
        }
    }
    throw std::logic_error("unknown light type");
}

}  // namespace ml
