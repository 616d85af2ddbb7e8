// VPL tracing and the VPL gather: the Halton sequence stratifies, VPL positions and bounce
// directions follow their densities (chi-square), VPL powers are unbiased for the light's power
// through every bounce (with Russian roulette), a pair's contribution is the slide's formula with
// each clamp mode, degenerate pairs give no non-finite value, and the gather and bias compensation
// are bit-identical at any thread count and any split into batches.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <memory>
#include <cmath>

#include "chi2.h"
#include "cpu/bias_compensation.h"
#include "cpu/vpl_gather.h"
#include "cpu/vpl_tracer.h"
#include "scene/gltf_loader.h"
#include "scene/scene_features.h"

namespace ml {
namespace {

Material diffuse(vec3 albedo) {
    Material m;
    m.base_color = albedo;
    m.metallic = 0.0f;
    m.roughness = 1.0f;
    m.specular = 0.0f;
    return m;
}

// A quad corner, corner + u, corner + u + v, corner + v; its normal is normalize(cross(u, v)).
void add_quad(Scene& s, vec3 corner, vec3 u, vec3 v, uint32_t material) {
    TriangleMesh& m = s.mesh;
    const auto base = static_cast<uint32_t>(m.positions.size());
    const vec3 n = glm::normalize(glm::cross(u, v));
    for (const vec3 p : {corner, corner + u, corner + u + v, corner + v}) {
        m.positions.push_back(p);
        m.normals.push_back(n);
        m.uvs.push_back(vec2(0.0f));
        s.bounds.extend(p);
    }
    m.triangles.push_back({base, base + 1, base + 2});
    m.triangles.push_back({base, base + 2, base + 3});
    m.material_ids.push_back(material);
    m.material_ids.push_back(material);
}

// The floor y = 0 over [-h, h]^2, normal +y.
void add_floor(Scene& s, float h, uint32_t material) {
    add_quad(s, vec3(-h, 0.0f, -h), vec3(0.0f, 0.0f, 2 * h), vec3(2 * h, 0.0f, 0.0f), material);
}

// The inside of the box [lo, hi] (normals inward); the bottom face gets `floor_material`.
void add_box_inside(Scene& s, vec3 lo, vec3 hi, uint32_t material, uint32_t floor_material) {
    const vec3 e = hi - lo;
    add_quad(s, lo, vec3(0, 0, e.z), vec3(e.x, 0, 0), floor_material);                 // y = lo, +y
    add_quad(s, vec3(lo.x, hi.y, lo.z), vec3(e.x, 0, 0), vec3(0, 0, e.z), material);   // y = hi, -y
    add_quad(s, lo, vec3(0, e.y, 0), vec3(0, 0, e.z), material);                       // x = lo, +x
    add_quad(s, vec3(hi.x, lo.y, lo.z), vec3(0, 0, e.z), vec3(0, e.y, 0), material);   // x = hi, -x
    add_quad(s, lo, vec3(e.x, 0, 0), vec3(0, e.y, 0), material);                       // z = lo, +z
    add_quad(s, vec3(lo.x, lo.y, hi.z), vec3(0, e.y, 0), vec3(e.x, 0, 0), material);   // z = hi, -z
}

PunctualLight point_light(vec3 position, float intensity) {
    PunctualLight l;
    l.type = PunctualLight::Type::point;
    l.position = position;
    l.intensity = vec3(intensity);
    return l;
}

PunctualLight spot_light(vec3 position, vec3 direction, float outer, PunctualLight::Falloff falloff) {
    PunctualLight l;
    l.type = PunctualLight::Type::spot;
    l.position = position;
    l.direction = glm::normalize(direction);
    l.intensity = vec3(1.0f);
    l.inner_cone = 0.0f;
    l.outer_cone = outer;
    l.falloff = falloff;
    return l;
}

// Everything trace_vpls needs, built once per scene.
struct World {
    Scene scene;
    std::unique_ptr<Bvh> bvh;
    std::unique_ptr<LightSampler> lights;
    std::unique_ptr<MaterialTable> materials;

    explicit World(Scene s) : scene(std::move(s)) {
        scene.features = compute_features(scene);
        bvh = std::make_unique<Bvh>(scene.mesh);
        lights = std::make_unique<LightSampler>(scene);
        materials = std::make_unique<MaterialTable>(scene);
    }
    VplSet trace(const VplTracerSettings& settings) const {
        return trace_vpls(scene, *bvh, *lights, *materials, settings);
    }
};

// A sampler for the chi-square harness (which calls it from several threads): each call takes the
// next light path and answers the chosen VPL's value, or nothing for a path that made none.
template <class Pick>
auto path_walker(const VplSet& set, Pick pick) {
    auto next = std::make_shared<std::atomic<uint32_t>>(0);
    return [&set, pick, next](Rng&) {
        const uint32_t path = (*next)++;
        return pick(set, set.first_of_path(path), set.first_of_path(path + 1));
    };
}

// -------------------------------------------------------------------------------------------------

TEST(Vpl, HaltonIsLowDiscrepancyInEachDimensionAndPair) {
    // One prime base per dimension: each dimension alone is a (scrambled) van der Corput sequence,
    // whose Kolmogorov distance to uniform after N points is O(log N / N); random points have
    // O(1 / sqrt N) (0.005 after 4096 points would be a 1-in-10^5 random event). Pairs of
    // dimensions fill a 16 x 16 grid evenly (a repeated prime would put them on a line).
    const HaltonSequence h(7);
    constexpr uint32_t n = 4096;
    for (uint32_t d : {0u, 1u, 4u, 5u, 20u, 40u}) {
        std::vector<double> u(n);
        for (uint32_t i = 0; i < n; ++i) {
            u[i] = h.sample(d, i);
            ASSERT_GE(u[i], 0.0);
            ASSERT_LT(u[i], 1.0);
        }
        std::sort(u.begin(), u.end());
        double ks = 0.0;
        for (uint32_t i = 0; i < n; ++i) ks = std::max({ks, std::abs(u[i] - double(i) / n), std::abs(u[i] - double(i + 1) / n)});
        EXPECT_LT(ks, 0.005) << "dimension " << d << " (base " << HaltonSequence::prime(d) << ")";
    }
    for (uint32_t d : {0u, 3u, 6u, 11u}) {
        std::vector<int> cells(256, 0);
        for (uint32_t i = 0; i < n; ++i)
            ++cells[std::min(15, int(h.sample(d, i) * 16)) * 16 + std::min(15, int(h.sample(d + 1, i) * 16))];
        const auto [lo, hi] = std::minmax_element(cells.begin(), cells.end());
        EXPECT_GE(*lo, 10) << "dimensions " << d << ", " << d + 1;
        EXPECT_LE(*hi, 22) << "dimensions " << d << ", " << d + 1;
    }
    // Different seeds permute differently.
    const HaltonSequence other(8);
    int same = 0;
    for (uint32_t i = 0; i < 64; ++i) same += h.sample(3, i) == other.sample(3, i);
    EXPECT_LT(same, 64);
}

// First-bounce VPLs under a punctual light land on the floor with the density the light's
// intensity profile gives: I(w) cos_floor / d^2 over the light's power.
void check_first_bounce(const PunctualLight& light, const std::function<double(vec2)>& density, VplSequence sequence) {
    Scene s;
    s.materials = {diffuse(vec3(0.5f))};
    add_floor(s, 2.0f, 0);
    s.lights = {light};
    const World w(std::move(s));
    VplTracerSettings settings;
    settings.light_paths = 200'000;
    settings.max_depth = 3;  // bounce 1 only
    settings.sequence = sequence;
    settings.seed = 3;
    const VplSet set = w.trace(settings);
    chi2::RectTest test;
    test.lo = vec2(-2.0f);
    test.hi = vec2(2.0f);
    test.nx = test.ny = 16;
    test.samples = settings.light_paths;
    auto sample = path_walker(set, [](const VplSet& v, size_t begin, size_t end) -> std::optional<vec2> {
        if (begin == end) return std::nullopt;
        EXPECT_EQ(end - begin, 1u);
        const Vpl& vpl = v.vpls[begin];
        EXPECT_EQ(vpl.bounce, 1);
        EXPECT_NEAR(vpl.position.y, 0.0f, 1e-5f);
        return vec2(vpl.position.x, vpl.position.z);
    });
    const chi2::Result r = chi2::test_rect(sample, density, test);
    EXPECT_TRUE(r.passed(0.01)) << (sequence == VplSequence::halton ? "halton\n" : "random\n") << r.report;
}

TEST(Vpl, FirstBounceUnderAPointLightChi2) {
    // Uniform emission: pdf per floor area = cos / (4 pi d^2) = h / (4 pi d^3).
    const float h = 1.0f;
    auto density = [h](vec2 p) {
        const double d = std::sqrt(double(p.x) * p.x + double(p.y) * p.y + h * h);
        return h / (4.0 * kPi * d * d * d);
    };
    check_first_bounce(point_light(vec3(0.0f, h, 0.0f), 2.0f), density, VplSequence::random);
    check_first_bounce(point_light(vec3(0.0f, h, 0.0f), 2.0f), density, VplSequence::halton);
}

TEST(Vpl, FirstBounceUnderACosineSpotChi2) {
    // I cos(theta): pdf per floor area = (cos / pi) cos / d^2 = h^2 / (pi d^4).
    const float h = 0.7f;
    auto density = [h](vec2 p) {
        const double d2 = double(p.x) * p.x + double(p.y) * p.y + h * h;
        return h * h / (kPi * d2 * d2);
    };
    const PunctualLight spot = spot_light(vec3(0.0f, h, 0.0f), vec3(0, -1, 0), kPi / 2, PunctualLight::Falloff::cosine);
    check_first_bounce(spot, density, VplSequence::random);
}

// Second-bounce VPLs: the direction from a first-bounce VPL to the next follows the BSDF's
// sampling density at the first one. A needle spot straight down makes the incidence normal.
void check_bounce_direction(Material floor_material, bool expect_glossy) {
    Scene s;
    s.materials = {diffuse(vec3(0.5f)), floor_material};
    add_box_inside(s, vec3(-5.0f, 0.0f, -5.0f), vec3(5.0f, 10.0f, 5.0f), 0, 1);
    s.lights = {spot_light(vec3(0.0f, 5.0f, 0.0f), vec3(0, -1, 0), 2e-3f, PunctualLight::Falloff::gltf)};
    const World w(std::move(s));
    ASSERT_EQ(w.scene.features.glossy, expect_glossy);
    const BsdfParams params = BsdfParams::from_gltf(floor_material.base_color, floor_material.metallic,
                                                    floor_material.roughness, floor_material.specular,
                                                    floor_material.specular_color);
    const Bsdf bsdf(params);
    VplTracerSettings settings;
    settings.light_paths = 200'000;
    settings.max_depth = 4;  // bounces 1 and 2
    settings.sequence = VplSequence::random;
    settings.seed = 5;
    const VplSet set = w.trace(settings);
    if (expect_glossy) {
        ASSERT_FALSE(set.glossy.empty());
        EXPECT_EQ(set.vpls[0].kind, VplKind::glossy);
    } else {
        EXPECT_TRUE(set.glossy.empty());
    }
    chi2::SphereTest test;
    test.grid.axis = vec3(0.0f, 1.0f, 0.0f);
    test.grid.band_edges = params.has_glossy() ? chi2::lobe_bands(14, 1.0 / (params.exponent + 1.0))
                                               : chi2::equal_area_bands(12);
    // Paths whose particle carries no energy (the spot's profile is 0 at its rim) make no VPL;
    // the others each hit the floor once, and then the box unless the BSDF sample failed.
    std::vector<uint32_t> lit;
    for (uint32_t path = 0; path < set.light_paths; ++path)
        if (set.first_of_path(path) != set.first_of_path(path + 1)) lit.push_back(path);
    ASSERT_GT(lit.size(), settings.light_paths * 9 / 10);
    test.samples = lit.size();
    auto next = std::make_shared<std::atomic<size_t>>(0);
    auto sample = [&, next](Rng&) -> std::optional<vec3> {
        const uint32_t path = lit[(*next)++];
        const size_t begin = set.first_of_path(path), end = set.first_of_path(path + 1);
        EXPECT_EQ(set.vpls[begin].bounce, 1);
        EXPECT_NEAR(set.vpls[begin].position.y, 0.0f, 1e-5f);
        if (end - begin != 2) return std::nullopt;
        return glm::normalize(set.vpls[begin + 1].position - set.vpls[begin].position);
    };
    // The floor's frame has +y as its normal; the pdf is symmetric about it, so y maps to z.
    auto pdf = [&](vec3 wi) { return double(bsdf.pdf(vec3(0, 0, 1), vec3(wi.x, wi.z, wi.y))); };
    const chi2::Result r = chi2::test_sphere(sample, pdf, test);
    EXPECT_TRUE(r.passed(0.01)) << r.report;
}

TEST(Vpl, DiffuseBounceDirectionsChi2) { check_bounce_direction(diffuse(vec3(0.6f)), false); }

TEST(Vpl, GlossyBounceDirectionsChi2) {
    Material m;  // half metal: a diffuse part and a Phong lobe of exponent 30
    m.base_color = vec3(0.7f);
    m.metallic = 0.5f;
    m.roughness = 0.5f;
    m.specular = 1.0f;
    check_bounce_direction(m, true);
}

// In a closed grey box of albedo a, every particle hits a wall: the VPLs of bounce k carry, per
// light path, the light's power times a^(k-1) in expectation, whatever Russian roulette does.
void check_power(VplSequence sequence) {
    Scene s;
    s.materials = {diffuse(vec3(0.5f))};
    add_box_inside(s, vec3(-1.0f), vec3(1.0f), 0, 0);
    s.lights = {point_light(vec3(0.1f, -0.2f, 0.3f), 0.25f)};
    const World w(std::move(s));
    VplTracerSettings settings;
    settings.light_paths = 40'000;
    settings.max_depth = 7;  // bounces 0..5
    settings.rr_depth = 2;   // roulette from the first bounce on
    settings.light_vpls = true;
    settings.sequence = sequence;
    settings.seed = 11;
    const VplSet set = w.trace(settings);
    EXPECT_EQ(set.light_paths, settings.light_paths);
    const double power = 4.0 * kPi * 0.25;
    for (int bounce = 0; bounce <= 5; ++bounce) {
        std::vector<double> per_path(set.light_paths, 0.0);
        for (const Vpl& v : set.vpls)
            if (v.bounce == bounce) {
                per_path[v.path] += v.power.x;
                EXPECT_EQ(v.power.x, v.power.y);
            }
        double mean = 0.0, m2 = 0.0;
        for (double x : per_path) mean += x;
        mean /= per_path.size();
        for (double x : per_path) m2 += (x - mean) * (x - mean);
        const double stderr_ = std::sqrt(m2 / (per_path.size() - 1) / per_path.size());
        const double expected = power * std::pow(0.5, std::max(0, bounce - 1));
        EXPECT_NEAR(mean, expected, 4.0 * stderr_ + 1e-6 * expected) << "bounce " << bounce;
        if (bounce == 0) {
            EXPECT_NEAR(mean, power, 1e-5 * power);  // every path starts with a light VPL
        }
    }
    // The bounce-0 VPLs of a point light sit on it and carry its intensity per selection.
    EXPECT_EQ(set.vpls[0].emitter, VplEmitter::punctual_light);
    EXPECT_NEAR(set.vpls[0].intensity.x, 0.25f, 1e-6f);
}

TEST(Vpl, PowersAreUnbiasedThroughEveryBounceRandom) { check_power(VplSequence::random); }
TEST(Vpl, PowersAreUnbiasedThroughEveryBounceHalton) { check_power(VplSequence::halton); }

TEST(Vpl, TargetCountIsMetAndDeterministic) {
    Scene s;
    s.materials = {diffuse(vec3(0.5f))};
    add_box_inside(s, vec3(-1.0f), vec3(1.0f), 0, 0);
    s.lights = {point_light(vec3(0.0f), 1.0f)};
    const World w(std::move(s));
    VplTracerSettings settings;
    settings.target_vpls = 5000;
    settings.max_depth = 6;
    settings.threads = 1;
    const VplSet a = w.trace(settings);
    EXPECT_NEAR(double(a.vpls.size()), 5000.0, 250.0);
    EXPECT_GT(a.light_paths, 0u);
    settings.threads = 2;
    const VplSet b = w.trace(settings);
    ASSERT_EQ(a.vpls.size(), b.vpls.size());
    for (size_t i = 0; i < a.vpls.size(); ++i) {
        EXPECT_EQ(a.vpls[i].position, b.vpls[i].position);
        EXPECT_EQ(a.vpls[i].power, b.vpls[i].power);
        EXPECT_EQ(a.vpls[i].path, b.vpls[i].path);
    }
    for (size_t i = 1; i < a.vpls.size(); ++i) EXPECT_LE(a.vpls[i - 1].path, a.vpls[i].path);
}

// -------------------------------------------------------------------------------------------------
// One pair: the slide's formula and the clamp modes.

struct Pair {
    Receiver r;
    Vpl v;
    VplSet set;
};

Pair facing_pair() {
    Pair p;
    p.r.position = vec3(0.3f, 0.0f, 0.4f);
    p.r.origin = p.r.position + vec3(0.0f, 1e-5f, 0.0f);
    p.r.ng = p.r.ns = vec3(0.0f, 1.0f, 0.0f);
    p.r.diffuse = vec3(0.5f, 0.25f, 0.125f) * kInvPi;
    p.r.weight = vec3(1.0f);
    p.r.segments = 1;
    p.v.position = vec3(0.0f, 1.0f, 0.0f);
    p.v.normal = vec3(0.0f, -1.0f, 0.0f);
    p.v.intensity = vec3(2.0f);
    p.v.target = p.v.position - vec3(0.0f, 1e-5f, 0.0f);
    p.v.bounce = 1;
    return p;
}

bool terms_of(const Pair& p, PairTerms& t, Ray& ray, int max_depth = 8) {
    return pair_terms(p.r, p.v, p.set, nullptr, nullptr, nullptr, max_depth, t, ray);
}

TEST(VplGather, PairIsTheSlidesFormula) {
    const Pair p = facing_pair();
    PairTerms t;
    Ray ray;
    ASSERT_TRUE(terms_of(p, t, ray));
    // d^2 = 1.25, cos_x = cos_p = 1 / sqrt(1.25): G = 0.8 / 1.25 = 0.64.
    EXPECT_NEAR(t.geometry, 0.64f, 1e-6f);
    EXPECT_NEAR(t.distance2, 1.25f, 1e-6f);
    const vec3 full = unclamped_contribution(t);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(full[c], 2.0f * p.r.diffuse[c] * 0.64f, 1e-6f);
    EXPECT_EQ(ray.origin, p.r.origin);
    EXPECT_NEAR(glm::length(ray.origin + ray.direction - p.v.target), 0.0f, 1e-6f);
    EXPECT_LT(ray.tmax, 1.0f);

    // geometry: min(G, c)
    EXPECT_NEAR(clamp_geometry(t, 0.5f).x, 2.0f * p.r.diffuse.x * 0.5f, 1e-6f);
    EXPECT_EQ(clamp_geometry(t, 1.0f), full);
    // distance: 1 / max(d^2, c^2)
    EXPECT_NEAR(clamp_distance(t, 1.2f).x, full.x * 1.25f / 1.44f, 1e-6f);
    EXPECT_EQ(clamp_distance(t, 1.0f), full);
    // brdf: min(c, f) per channel
    const vec3 b = clamp_brdf(t, 0.1f);
    EXPECT_NEAR(b.x, 2.0f * 0.1f * 0.64f, 1e-6f);        // 0.5 / pi > 0.1: clamped
    EXPECT_NEAR(b.z, full.z, 1e-7f);                      // 0.125 / pi < 0.1: not
    // contribution: the pixel's share at most c in luminance
    const vec3 k = clamp_contribution(t, 0.01f, 0.5f);
    EXPECT_NEAR(luminance(k) * 0.5f, 0.01f, 1e-6f);
    EXPECT_EQ(clamp_contribution(t, 10.0f, 0.5f), full);
    // Light VPLs (bounce 0) carry the direct light and are never clamped.
    Pair light = facing_pair();
    light.v.bounce = 0;
    light.v.emitter = VplEmitter::area_light;
    ASSERT_TRUE(terms_of(light, t, ray));
    EXPECT_EQ(clamped_contribution(t, {ClampMode::geometry, 1e-3f, 0.0f}), unclamped_contribution(t));
}

TEST(VplGather, DegeneratePairsGiveNothingNonFinite) {
    PairTerms t;
    Ray ray;
    Pair p = facing_pair();
    p.v.position = p.r.position;  // d = 0: the VPL on the receiver itself
    EXPECT_FALSE(terms_of(p, t, ray));
    p.v.position = p.r.position + vec3(0.0f, 1e-22f, 0.0f);  // d -> 0 above the receiver
    if (terms_of(p, t, ray)) {
        EXPECT_TRUE(std::isfinite(t.geometry) && is_finite(unclamped_contribution(t)));
    }
    p = facing_pair();
    p.v.position = vec3(1.0f, 0.0f, 0.0f);  // a VPL lying in the receiving plane
    p.v.normal = vec3(0.0f, 1.0f, 0.0f);
    EXPECT_FALSE(terms_of(p, t, ray));
    p.v.normal = vec3(0.0f, -1.0f, 0.0f);
    EXPECT_FALSE(terms_of(p, t, ray));
    p = facing_pair();  // grazing at the receiver: finite, and small
    p.v.position = vec3(10.0f, 1e-4f, 0.0f);
    p.v.normal = vec3(-1.0f, 0.0f, 0.0f);
    ASSERT_TRUE(terms_of(p, t, ray));
    EXPECT_TRUE(is_finite(unclamped_contribution(t)));
    EXPECT_LT(t.geometry, 1e-5f);
    p = facing_pair();  // behind the VPL
    p.v.normal = vec3(0.0f, 1.0f, 0.0f);
    EXPECT_FALSE(terms_of(p, t, ray));
    p = facing_pair();  // behind the receiver
    p.v.position = vec3(0.0f, -1.0f, 0.0f);
    p.v.normal = vec3(0.0f, 1.0f, 0.0f);
    EXPECT_FALSE(terms_of(p, t, ray));
    p = facing_pair();  // max_depth: camera 1 + connection 1 + bounce 1 = 3 segments
    EXPECT_TRUE(terms_of(p, t, ray, 3));
    EXPECT_FALSE(terms_of(p, t, ray, 2));
}

TEST(VplGather, VplsOnTheReceiversGiveNoNonFiniteSum) {
    // VPLs placed exactly at receivers and a hair above them, through the whole gather (its
    // vectorised path for diffuse VPLs, the scalar one for glossy receivers and punctual lights).
    const Scene scene = load_gltf(std::string(ML_SCENES_DIR) + "/cornell-box.gltf");
    const Bvh bvh(scene.mesh);
    const MaterialTable materials(scene);
    const PinholeCamera camera(scene.default_camera(), 12, 12);
    GBuffer g = make_gbuffer(scene, bvh, materials, camera, 1, 0, 8, 1);
    VplSet set;
    set.light_paths = 1;
    set.punctual.push_back({PunctualLight{}});
    for (size_t i = 0; i < g.receivers.size(); i += 3) {
        const Receiver& r = g.receivers[i];
        if (r.segments == 0) continue;
        for (const float lift : {0.0f, 1e-30f, 1e-19f, 1e-7f}) {
            Vpl v;
            v.position = r.position + lift * r.ng;
            v.normal = -r.ng;  // facing the receiver
            v.target = v.position;
            v.intensity = v.power = vec3(1.0f);
            v.bounce = 1;
            v.path = 0;
            set.vpls.push_back(v);
            v.emitter = VplEmitter::punctual_light;
            v.extra = 0;
            v.normal = vec3(0.0f);
            set.vpls.push_back(v);
        }
    }
    ASSERT_GT(set.vpls.size(), 50u);
    for (const ClampMode mode : {ClampMode::none, ClampMode::geometry, ClampMode::distance, ClampMode::brdf,
                                 ClampMode::contribution}) {
        GatherSettings gs;
        gs.clamp = {mode, 0.5f, 1.0f};
        GatherSums sums(g.receiver_count());
        gather(g, set, 0, set.vpls.size(), bvh, gs, sums);
        for (double x : sums.clamped) ASSERT_TRUE(std::isfinite(x)) << to_string(mode);
        for (double x : sums.missing) ASSERT_TRUE(std::isfinite(x)) << to_string(mode);
    }
}

// -------------------------------------------------------------------------------------------------
// The gather and the compensation on the Cornell box: identical at any thread count and batch split.

struct Cornell {
    Scene scene = load_gltf(std::string(ML_SCENES_DIR) + "/cornell-box.gltf");
    Bvh bvh{scene.mesh};
    LightSampler lights{scene};
    MaterialTable materials{scene};
};

TEST(VplGather, BitIdenticalAtAnyThreadCountAndBatchSplit) {
    const Cornell c;
    const PinholeCamera camera(c.scene.default_camera(), 20, 16);
    const GBuffer g = make_gbuffer(c.scene, c.bvh, c.materials, camera, 2, 1, 8, 2);
    VplTracerSettings vs;
    vs.target_vpls = 300;
    vs.seed = 2;
    const VplSet set = trace_vpls(c.scene, c.bvh, c.lights, c.materials, vs);
    ASSERT_GT(set.vpls.size(), 200u);
    GatherSettings gs;
    gs.clamp = {ClampMode::distance, 0.1f, 0.0f};
    std::vector<GatherSums> runs;
    for (int threads : {1, 2}) {
        gs.threads = threads;
        GatherSums sums(g.receiver_count());
        gather(g, set, 0, set.vpls.size(), c.bvh, gs, sums);
        runs.push_back(std::move(sums));
    }
    GatherSums split(g.receiver_count());
    const size_t cut = set.first_of_path(set.light_paths / 3);
    gather(g, set, 0, cut, c.bvh, gs, split);
    gather(g, set, cut, set.vpls.size(), c.bvh, gs, split);
    runs.push_back(std::move(split));
    double total = 0.0, lost = 0.0;
    for (size_t i = 0; i < runs[0].clamped.size(); ++i) {
        total += runs[0].clamped[i];
        lost += runs[0].missing[i];
        EXPECT_GE(runs[0].missing[i], 0.0);  // clamping only ever removes energy
    }
    EXPECT_GT(total, 0.0);
    EXPECT_GT(lost, 0.0);  // and here it does
    for (size_t k = 1; k < runs.size(); ++k) {
        EXPECT_EQ(runs[k].clamped, runs[0].clamped) << "run " << k;
        EXPECT_EQ(runs[k].missing, runs[0].missing) << "run " << k;
        EXPECT_EQ(runs[k].rays, runs[0].rays);
    }

    BiasCompensationSettings bs;
    bs.clamp = gs.clamp;
    bs.seed = 4;
    std::vector<BiasSums> bias;
    for (int threads : {1, 2}) {
        bs.threads = threads;
        BiasSums sums(g.receiver_count());
        compensate_bias(c.scene, c.bvh, c.lights, c.materials, g, bs, 4, sums);
        bias.push_back(std::move(sums));
    }
    BiasSums passes(g.receiver_count());
    compensate_bias(c.scene, c.bvh, c.lights, c.materials, g, bs, 1, passes);
    compensate_bias(c.scene, c.bvh, c.lights, c.materials, g, bs, 3, passes);
    EXPECT_EQ(bias[0].sum, bias[1].sum);
    EXPECT_EQ(passes.sum, bias[0].sum);
    EXPECT_EQ(passes.samples, 4u);
    EXPECT_GT(bias[0].paths, 0u);
}

}  // namespace
}  // namespace ml
