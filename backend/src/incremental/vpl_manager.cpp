#include "incremental/vpl_manager.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <stdexcept>
#include <string>

#include "core/rng.h"
#include "core/sampling.h"

namespace ml {
namespace {

constexpr uint64_t kPatternTag = 0x49495270617474ull;  // "IIRpatt"
constexpr float kShadowTmax = 1.0f - 1e-4f;  // shadow rays end just short of the VPL's offset point
// "Behind the spot" is cos(theta) below this, not below 0: a VPL made on the disc's rim (the best
// spot is often there) lies in the spot's plane, and a light that moves in that plane keeps it
// there, where float round-off alone would otherwise delete it at random.
constexpr float kBehindCos = -1e-5f;

// The radical inverse in base 2 and 3 (Halton 1964): the regenerate modes' well-spread pattern.
double radical_inverse(uint32_t i, uint32_t base) {
    double inv = 1.0 / base, f = inv, r = 0.0;
    for (; i > 0; i /= base, f *= inv) r += f * double(i % base);
    return r;
}

uint64_t hash_bits(uint64_t h, float x) { return hash_combine(h, std::bit_cast<uint32_t>(x)); }
uint64_t hash_bits(uint64_t h, double x) { return hash_combine(h, std::bit_cast<uint64_t>(x)); }
uint64_t hash_vec(uint64_t h, vec3 v) { return hash_bits(hash_bits(hash_bits(h, v.x), v.y), v.z); }

void erase_id(std::vector<IirVpl>& vpls, uint32_t id, IirVpl* out) {
    auto it = std::find_if(vpls.begin(), vpls.end(), [id](const IirVpl& v) { return v.id == id; });
    if (it == vpls.end()) throw std::logic_error("iir: no VPL " + std::to_string(id));
    if (out) *out = *it;
    vpls.erase(it);
}

void count_deletion(IirCounts& c, IirDeleteReason r) {
    switch (r) {
        case IirDeleteReason::behind: ++c.deleted_behind; break;
        case IirDeleteReason::occluded: ++c.deleted_occluded; break;
        case IirDeleteReason::backfacing: ++c.deleted_backfacing; break;
        case IirDeleteReason::escape_hits: ++c.deleted_escape_hits; break;
        case IirDeleteReason::worst: ++c.deleted_worst; break;
        case IirDeleteReason::regenerated: ++c.deleted_regenerated; break;
    }
}

void record_deletion(IirFrameState& s, const IirVpl& v, IirDeleteReason r) {
    s.deleted.push_back(v);
    s.deleted_reason.push_back(r);
    count_deletion(s.counts, r);
}

bool radiates(const BsdfParams& b) { return b.has_diffuse() || b.has_glossy(); }

}  // namespace

const char* to_string(IirDeleteReason reason) {
    switch (reason) {
        case IirDeleteReason::behind: return "behind";
        case IirDeleteReason::occluded: return "occluded";
        case IirDeleteReason::backfacing: return "backfacing";
        case IirDeleteReason::escape_hits: return "escape_hits";
        case IirDeleteReason::worst: return "worst";
        case IirDeleteReason::regenerated: return "regenerated";
    }
    return "?";
}

IirUpdate parse_iir_update(const std::string& name) {
    if (name == "incremental") return IirUpdate::incremental;
    if (name == "regenerate") return IirUpdate::regenerate;
    if (name == "regenerate_fixed") return IirUpdate::regenerate_fixed;
    throw std::invalid_argument("unknown iir update \"" + name + "\"");
}

IirVpl IirManager::create(const SpotPose& pose, DiscVec p, uint32_t id, uint32_t frame, IirCounts& counts) const {
    IirVpl v;
    v.id = id;
    v.born = frame;
    v.disc = p;
    const vec3 dir = disc_to_direction(pose.frame, vec2(float(p.x), float(p.y)));
    const Hit hit = bvh_.intersect(Ray{pose.position, dir, kInfinity});
    ++counts.creation_rays;
    ++counts.created;
    if (!hit) {
        v.escaped = true;
        v.position = dir;
        ++counts.created_escaped;
        return v;
    }
    // The first hit (one bounce), as the VPL tracer makes it: normals on the side the light sees.
    const SurfacePoint sp = surface_point(scene_.mesh, hit);
    const vec3 wo = -dir;
    v.position = sp.position;
    v.normal = glm::dot(sp.geometric_normal, wo) >= 0.0f ? sp.geometric_normal : -sp.geometric_normal;
    vec3 ns = glm::dot(sp.shading_normal, v.normal) >= 0.0f ? sp.shading_normal : -sp.shading_normal;
    if (glm::dot(ns, wo) <= 0.0f) ns = v.normal;
    v.shading_normal = ns;
    v.bsdf = materials_.bsdf_params(sp);
    v.target = bvh_.offset()(sp.position, v.normal);
    if (radiates(v.bsdf)) ++counts.shadow_maps_rendered;
    return v;
}

// Step 4: `count` new VPLs, each at the best spot of the disc as it stands.
void IirManager::fill(IirFrameState& s, DiscTriangulation& t, uint32_t count) const {
    for (uint32_t i = 0; i < count; ++i) {
        const DiscTriangulation::Spot spot = t.best_spot();
        const uint32_t id = s.next_id++;
        s.vpls.push_back(create(s.pose, spot.point, id, s.frame, s.counts));
        t.insert(id, spot.point);
    }
}

// The regenerate modes (the baselines): every VPL new, at a Halton pattern of the disc shifted by a
// random offset (Cranley-Patterson rotation): a new offset every frame, or the same one.
void IirManager::regenerate(IirFrameState& s, DiscTriangulation& t) const {
    const uint64_t stream = settings_.update == IirUpdate::regenerate ? uint64_t(s.frame) + 1 : 0;
    Rng rng(hash_combine(settings_.seed ^ kPatternTag, stream));
    const double u0 = rng.uniform(), u1 = rng.uniform();
    for (uint32_t i = 0; i < settings_.budget; ++i) {
        const double a = std::fmod(radical_inverse(i, 2) + u0, 1.0), b = std::fmod(radical_inverse(i, 3) + u1, 1.0);
        const vec2 q = sample_disk_concentric(vec2(float(a), float(b)));
        const DiscVec p{q.x, q.y};
        const uint32_t id = s.next_id++;
        s.vpls.push_back(create(s.pose, p, id, s.frame, s.counts));
        t.insert(id, p);
    }
}

// Step 5: the weights A_i, and what identifies the set.
void IirManager::finish(IirFrameState& s, DiscTriangulation& t) const {
    std::sort(s.vpls.begin(), s.vpls.end(), [](const IirVpl& a, const IirVpl& b) { return a.id < b.id; });
    const auto cells = t.voronoi_cells();  // increasing id, like s.vpls
    if (cells.size() != s.vpls.size()) throw std::logic_error("iir: disc and VPL list disagree");
    s.weight_sum = 0.0;
    uint64_t h = hash_vec(hash_vec(0x49495273657473ull, s.pose.position), s.pose.axis());
    for (size_t i = 0; i < cells.size(); ++i) {
        IirVpl& v = s.vpls[i];
        if (cells[i].id != v.id) throw std::logic_error("iir: disc and VPL ids disagree");
        v.weight = cells[i].area;
        v.disc = t.point(v.id);
        s.weight_sum += v.weight;
        h = hash_bits(hash_vec(hash_combine(h, v.id), v.position), v.weight);
    }
    s.content_hash = h;
}

IirFrameState IirManager::first(const SpotPose& pose) const {
    IirFrameState s;
    s.frame = 0;
    s.pose = pose;
    s.moved = true;
    DiscTriangulation t;
    if (settings_.update == IirUpdate::incremental) fill(s, t, settings_.budget);
    else regenerate(s, t);
    finish(s, t);
    return s;
}

IirFrameState IirManager::advance(const IirFrameState& prev, const SpotPose& pose) const {
    IirFrameState s;
    s.frame = prev.frame + 1;
    s.pose = pose;
    s.moved = !(pose == prev.pose);
    s.next_id = prev.next_id;
    DiscTriangulation t;

    if (settings_.update != IirUpdate::incremental) {
        for (const IirVpl& v : prev.vpls) record_deletion(s, v, IirDeleteReason::regenerated);
        regenerate(s, t);
        finish(s, t);
        return s;
    }
    // The light stands still and nothing is missing: the same set, no work (slide "VPL Reuse").
    if (!s.moved && prev.vpls.size() >= settings_.budget) {
        s.vpls = prev.vpls;
        s.weight_sum = prev.weight_sum;
        s.content_hash = prev.content_hash;
        return s;
    }

    const vec3 light = pose.position;
    if (s.moved) {
        // 1. Delete invalid VPLs. The cheap tests first; one stream of occlusion rays for the rest.
        std::vector<IirVpl> candidates;
        std::vector<Ray> rays;
        for (const IirVpl& v : prev.vpls) {
            if (v.escaped) {
                // A direction that left the scene: still in front, and still leaving it?
                if (!(glm::dot(v.position, pose.axis()) >= kBehindCos)) {
                    record_deletion(s, v, IirDeleteReason::behind);
                    continue;
                }
                ++s.counts.occlusion_rays;
                if (bvh_.intersect(Ray{light, v.position, kInfinity})) {
                    record_deletion(s, v, IirDeleteReason::escape_hits);
                    continue;
                }
                IirVpl kept = v;
                const vec2 d = direction_to_disc(pose.frame, v.position);
                kept.disc = {d.x, d.y};
                s.vpls.push_back(kept);
                ++s.counts.reprojected;
                continue;
            }
            const vec3 to = v.position - light;
            const float dist = glm::length(to);
            float cos_theta = -2.0f;
            if (dist > 0.0f) direction_to_disc(pose.frame, to / dist, &cos_theta);
            if (!(cos_theta >= kBehindCos)) {
                record_deletion(s, v, IirDeleteReason::behind);
                continue;
            }
            if (!(glm::dot(v.normal, -to) > 0.0f)) {  // the light now shines on its back
                record_deletion(s, v, IirDeleteReason::backfacing);
                continue;
            }
            candidates.push_back(v);
            rays.push_back(Ray{light, v.target - light, kShadowTmax});
        }
        std::vector<uint8_t> occluded(rays.size(), 0);
        if (!rays.empty()) bvh_.occluded(rays, occluded);
        s.counts.occlusion_rays += rays.size();
        // 2. Reproject the rest onto the disc of the new pose.
        for (size_t i = 0; i < candidates.size(); ++i) {
            IirVpl v = candidates[i];
            if (occluded[i]) {
                record_deletion(s, v, IirDeleteReason::occluded);
                continue;
            }
            const vec2 d = direction_to_disc(pose.frame, glm::normalize(v.position - light));
            v.disc = {d.x, d.y};
            s.vpls.push_back(v);
            ++s.counts.reprojected;
        }
        std::sort(s.vpls.begin(), s.vpls.end(), [](const IirVpl& a, const IirVpl& b) { return a.id < b.id; });
    } else {
        s.vpls = prev.vpls;  // the same disc points
    }
    for (const IirVpl& v : s.vpls) t.insert(v.id, v.disc);

    // 3. Delete more VPLs if the budget says so: greedily the worst.
    while (t.size() > settings_.budget) {
        const auto w = t.worst();
        IirVpl gone;
        erase_id(s.vpls, w->id, &gone);
        gone.disc = t.point(w->id);
        t.remove(w->id);
        record_deletion(s, gone, IirDeleteReason::worst);
    }
    // 4. Create new VPLs: first what the budget lacks, within the per-frame budget ...
    const uint32_t missing = settings_.budget - uint32_t(t.size());
    fill(s, t, std::min(missing, settings_.new_per_frame));
    // ... then, if the light moved, trade the worst VPL for the best spot while that improves the
    // distribution by the ratio asked (deleting the worst first: its own gap is not a candidate).
    while (s.moved && s.counts.created < settings_.new_per_frame) {
        const auto w = t.worst();
        if (!w) break;
        // A VPL made this frame is never traded away again: that would spend the budget (and a
        // shadow map) on nothing.
        if (std::find_if(s.vpls.begin(), s.vpls.end(), [&](const IirVpl& v) { return v.id == w->id; })->born ==
            s.frame)
            break;
        const DiscVec wp = t.point(w->id);
        t.remove(w->id);
        const DiscTriangulation::Spot spot = t.best_spot();
        if (!(spot.radius > settings_.replace_ratio * w->shortest)) {
            t.insert(w->id, wp);
            break;
        }
        IirVpl gone;
        erase_id(s.vpls, w->id, &gone);
        gone.disc = wp;
        record_deletion(s, gone, IirDeleteReason::worst);
        const uint32_t id = s.next_id++;
        s.vpls.push_back(create(s.pose, spot.point, id, s.frame, s.counts));
        t.insert(id, spot.point);
    }
    // 5. The intensities' weights.
    finish(s, t);
    return s;
}

DiscTriangulation triangulate(const IirFrameState& state) {
    DiscTriangulation t;
    for (const IirVpl& v : state.vpls) t.insert(v.id, v.disc);
    return t;
}

VplSet frame_vpl_set(const IirFrameState& state, vec3 intensity, bool glossy, std::vector<uint32_t>* order) {
    VplSet set;
    set.light_paths = 1;  // powers are absolute: the gather's sums are radiance
    set.light_vpls = false;
    if (order) order->clear();
    for (uint32_t k = 0; k < state.vpls.size(); ++k) {
        const IirVpl& s = state.vpls[k];
        if (s.escaped || !radiates(s.bsdf)) continue;
        // Phi_i = I0 A_i: the spot's power pi I0 times the cell's share A_i / pi of the disc.
        const vec3 phi = intensity * float(s.weight);
        const vec3 wo = glm::normalize(state.pose.position - s.position);
        const float cos_g = glm::dot(wo, s.normal);
        // Shading normals: the adjoint BSDF's |wo.ns| / |wo.ng| (Veach 1997 sec. 5.3), as the tracer.
        const float s_in = cos_g > 0.0f ? std::max(0.0f, glm::dot(wo, s.shading_normal)) / cos_g : 0.0f;
        Vpl v;
        v.position = s.position;
        v.normal = s.normal;
        v.power = phi;
        v.target = s.target;
        v.path = 0;
        v.light = 0;
        v.bounce = 1;
        v.emitter = VplEmitter::surface;
        const bool lobe = glossy && s.bsdf.has_glossy();
        const vec3 albedo = s.bsdf.has_glossy() && !glossy ? s.bsdf.diffuse + s.bsdf.specular : s.bsdf.diffuse;
        v.intensity = phi * (s_in * kInvPi) * albedo;  // vpl.h: Phi s kd / pi
        v.kind = VplKind::diffuse;
        if (lobe) {
            BsdfParams l = s.bsdf;
            l.diffuse = vec3(0.0f);
            const Basis frame = Basis::from_normal(s.shading_normal);
            v.kind = VplKind::glossy;
            v.extra = static_cast<uint32_t>(set.glossy.size());
            set.glossy.push_back({frame, frame.to_local(wo), l, phi * s_in});
        }
        set.vpls.push_back(v);
        if (order) order->push_back(k);
    }
    return set;
}

}  // namespace ml
