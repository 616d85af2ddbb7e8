#pragma once
// Every light of a scene in one table, chosen in proportion to its power: emissive triangles
// (area lights) and KHR_lights_punctual point, spot and directional lights. Two kinds of samples:
// towards a shading point (next-event estimation) and out of a light (particle and VPL tracing).
#include <bit>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <type_traits>
#include <vector>

#include "core/math.h"
#include "core/sampling.h"
#include "scene/scene.h"

namespace ml {

class LightSampler {
public:
    explicit LightSampler(const Scene& scene);

    bool empty() const { return table_.empty(); }
    size_t light_count() const { return entries_.size(); }
    double total_power() const { return total_power_; }  // W, by the channel average

    struct DirectSample {
        vec3 wi;           // unit, from the shading point towards the light
        float distance;    // to the light point (infinite for directional lights)
        vec3 light_normal; // geometric normal of the light point (zero for punctual lights)
        vec3 radiance;     // area: emitted radiance; punctual: irradiance I/d^2 (or E) at normal incidence
        float pdf;         // area: solid-angle pdf incl. the selection; punctual: the selection pmf
        bool delta;        // a punctual light, not reachable by BSDF sampling
    };
    // A light point for next-event estimation at x; empty when the chosen light cannot reach x.
    std::optional<DirectSample> sample_direct(vec3 x, float u_select, vec2 u) const;
    // The same for W shading points, lane by lane: area lights in SIMD, punctual ones one by one.
    template <int W>
    struct DirectLanes {
        Vec3Lanes<W> wi, light_normal, radiance;
        typename Lanes<W>::F distance, pdf;
        typename Lanes<W>::I delta, valid;  // valid: sample_direct would not be empty
        DirectSample lane(int k) const {
            return {wi.lane(k), distance[k], light_normal.lane(k), radiance.lane(k), pdf[k], delta[k] != 0};
        }
    };
    template <int W>
    DirectLanes<W> sample_direct(const Vec3Lanes<W>& x, typename Lanes<W>::F u_select, typename Lanes<W>::F u0,
                                 typename Lanes<W>::F u1, typename Lanes<W>::I on) const;
    // The solid-angle pdf with which sample_direct(x) picks point y (normal ny) of emissive `triangle`.
    float pdf_direct(vec3 x, uint32_t triangle, vec3 y, vec3 ny) const;

    struct EmissionSample {
        vec3 position;
        vec3 normal;     // surface normal on the emitting side (zero for punctual lights)
        vec3 direction;  // unit
        vec3 flux;       // the particle's initial weight: Le cos / (pdf_pos pdf_dir pmf), in W
        bool on_surface; // an area light: the first vertex lies on scene geometry
        uint32_t light;  // the light's index in this table
    };
    // A photon / light sub-path start (Veach 1997 ch. 10): position, direction and weight.
    std::optional<EmissionSample> sample_emission(float u_select, vec2 u_position, vec2 u_direction) const;

    float selection_pmf(uint32_t light) const { return table_.pmf(light); }

private:
    // All 32-bit words, which sample_direct's lanes gather field by field.
    struct Entry {
        enum class Kind : int32_t { triangle, punctual } kind;
        uint32_t index;  // triangle id or index into Scene::lights
        float power;
        float area = 0.0f;   // triangles: kept so that sampling never recomputes them
        vec3 normal{0.0f};
        uvec3 corners{0u};   // triangles: the vertex indices, and the material's emission
        vec3 emission{0.0f};
        int32_t one_sided = 0;  // -1 where the material is not double-sided: a lane mask
    };
    float spot_power_factor(const PunctualLight& light) const;  // integral of the profile over the sphere
    // Uniform points on W triangles (their vertex indices `corner`), lane by lane.
    template <int W>
    Vec3Lanes<W> points_on_triangles(const typename Lanes<W>::I (&corner)[3], typename Lanes<W>::F u0,
                                     typename Lanes<W>::F u1) const {
        const TriangleMesh& mesh = scene_.mesh;
        typename Lanes<W>::F b1, b2;
        sample_triangle_barycentric<W>(u0, u1, b1, b2);
        return (1.0f - b1 - b2) * Vec3Lanes<W>::gather(mesh.positions.data(), corner[0]) +
               b1 * Vec3Lanes<W>::gather(mesh.positions.data(), corner[1]) +
               b2 * Vec3Lanes<W>::gather(mesh.positions.data(), corner[2]);
    }
    std::optional<DirectSample> sample_punctual(const PunctualLight& light, vec3 x, float pmf) const;

    const Scene& scene_;
    std::vector<Entry> entries_;
    std::vector<int32_t> entry_of_triangle_;  // -1 for non-emissive triangles
    AliasTable table_;
    double total_power_ = 0.0;
    vec3 scene_center_;
    float scene_radius_;
};

template <int W>
LightSampler::DirectLanes<W> LightSampler::sample_direct(const Vec3Lanes<W>& x, typename Lanes<W>::F u_select,
                                                         typename Lanes<W>::F u0, typename Lanes<W>::F u1,
                                                         typename Lanes<W>::I on) const {
    using L = Lanes<W>;
    using V = Vec3Lanes<W>;
    DirectLanes<W> s{};
    if (table_.empty()) return s;
    using I = typename L::I;
    I index;
    typename L::F pmf;
    table_.sample<W>(on ? u_select : typename L::F{}, index, pmf);  // lanes off draw entry 0, unused
    // The chosen entries' fields (a punctual entry's triangle fields are zeros, unused).
    static_assert(std::is_standard_layout_v<Entry>);
    const Entry* e = entries_.data();
    auto word = [&](size_t offset) { return L::gather_field(e, offset, index); };
    auto int_word = [&](size_t offset) { return std::bit_cast<I>(word(offset)); };
    auto vector = [&](size_t offset) { return V{word(offset), word(offset + 4), word(offset + 8)}; };
    const I punctual = on & (int_word(offsetof(Entry, kind)) == int32_t(Entry::Kind::punctual));
    const I corner[3] = {int_word(offsetof(Entry, corners)), int_word(offsetof(Entry, corners) + 4),
                         int_word(offsetof(Entry, corners) + 8)};
    const typename L::F area = punctual ? L::splat(1.0f) : word(offsetof(Entry, area));
    const V ny = vector(offsetof(Entry, normal)), emission = vector(offsetof(Entry, emission));
    const I one_sided = int_word(offsetof(Entry, one_sided));
    // An area light: a point y on the triangle, seen from x under solid-angle density
    // pmf / area * d^2 / |cos_light|.
    const V y = points_on_triangles<W>(corner, u0, u1);
    const V to_light = y - x;
    const typename L::F d2 = dot(to_light, to_light);
    s.distance = L::sqrt(d2);
    s.wi = to_light / s.distance;
    const typename L::F cos_light = -dot(ny, s.wi);
    s.valid = on & ~punctual & (d2 > 0.0f) & (cos_light != 0.0f) & ~(one_sided & (cos_light < 0.0f));
    s.light_normal = ny;
    s.radiance = emission;
    s.pdf = pmf / area * d2 / L::abs(cos_light);
    L::for_each(punctual, [&](int k) {
        const auto p = sample_punctual(scene_.lights[entries_[uint32_t(index[k])].index], x.lane(k), pmf[k]);
        if (!p) return;
        s.valid[k] = -1;
        s.wi.set_lane(k, p->wi);
        s.distance[k] = p->distance;
        s.light_normal.set_lane(k, p->light_normal);
        s.radiance.set_lane(k, p->radiance);
        s.pdf[k] = p->pdf;
        s.delta[k] = -1;
    });
    return s;
}

}  // namespace ml
