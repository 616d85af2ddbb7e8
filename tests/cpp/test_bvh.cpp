// Ray queries: scalar, packet and stream agree; barycentric hit points land on the surface; a
// closed mesh keeps rays in; the origin offset lets a ray leave its surface, and no more, from a
// 0.1 mm scene to a 10 km one.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <string>

#include "core/rng.h"
#include "core/sampling.h"
#include "rt/bvh.h"
#include "scene/gltf_loader.h"
#include "scene/surface_point.h"

namespace ml {
namespace {

// An axis-aligned closed box of side `size` centred at `centre`, normals facing inwards.
TriangleMesh box(float size, vec3 centre) {
    TriangleMesh m;
    const float h = 0.5f * size;
    for (int i = 0; i < 8; ++i)
        m.positions.push_back(centre + vec3(i & 1 ? h : -h, i & 2 ? h : -h, i & 4 ? h : -h));
    const uint32_t faces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
    for (const auto& f : faces) {
        m.triangles.push_back({f[0], f[1], f[2]});
        m.triangles.push_back({f[0], f[2], f[3]});
    }
    m.normals.assign(8, vec3(0.0f, 0.0f, 1.0f));
    m.uvs.assign(8, vec2(0.0f));
    m.material_ids.assign(m.triangles.size(), 0);
    return m;
}

TEST(Bvh, PacketAndStreamAgreeWithScalar) {
    const TriangleMesh mesh = box(2.0f, vec3(0.0f));
    const Bvh bvh(mesh);
    Rng rng(4);
    std::vector<Ray> rays(1000);
    for (auto& r : rays) {
        r.origin = vec3(rng.uniform(), rng.uniform(), rng.uniform()) * 1.6f - 0.8f;
        r.direction = sample_uniform_sphere(rng.uniform2());
        r.tmax = rng.uniform() * 2.0f;
    }
    std::vector<Hit> hits(rays.size());
    bvh.intersect(rays, hits);
    std::vector<uint8_t> blocked(rays.size());
    bvh.occluded(rays, blocked);
    int n_hits = 0;
    for (size_t i = 0; i < rays.size(); ++i) {
        const Hit scalar = bvh.intersect(rays[i]);
        ASSERT_EQ(bool(scalar), bool(hits[i])) << i;
        n_hits += bool(scalar);
        if (scalar) {
            EXPECT_EQ(scalar.triangle, hits[i].triangle);
            EXPECT_FLOAT_EQ(scalar.t, hits[i].t);
        }
        EXPECT_EQ(bvh.occluded(rays[i]), bool(blocked[i]));
        EXPECT_EQ(bool(scalar), bool(blocked[i]));
    }
    EXPECT_GT(n_hits, 100);
    EXPECT_LT(n_hits, 900);
}

// The path tracer traces a pixel's samples as packets of any occupancy, and promises the same
// image for any split of its samples into passes: so a packet's hits must equal single rays' bit
// for bit, for coherent rays (a camera's) and scattered ones, whatever lanes are live.
TEST(Bvh, MaskedPacketsEqualSingleRaysBitForBit) {
    const TriangleMesh mesh = box(2.0f, vec3(0.0f));
    const Bvh bvh(mesh);
    Rng rng(11);
    int hits_seen = 0, blocked_seen = 0;
    for (int round = 0; round < 2000; ++round) {
        const bool coherent = round % 2 == 0;
        const int n = 1 + int(rng.uniform() * Bvh::kPacketSize);
        const uint32_t live = rng.next_u32() | (round % 3 == 0 ? 0xFFFFu : 0u);
        const vec3 eye = vec3(rng.uniform(), rng.uniform(), rng.uniform()) * 1.6f - 0.8f;
        const vec3 axis = sample_uniform_sphere(rng.uniform2());
        Ray rays[Bvh::kPacketSize];
        for (int k = 0; k < n; ++k) {
            const vec3 d = coherent ? axis + 0.05f * sample_uniform_sphere(rng.uniform2()) : sample_uniform_sphere(rng.uniform2());
            rays[k] = {coherent ? eye : vec3(rng.uniform(), rng.uniform(), rng.uniform()) * 1.6f - 0.8f, d,
                       rng.uniform() < 0.5f ? kInfinity : rng.uniform() * 2.0f};
        }
        Hit hits[Bvh::kPacketSize];
        bvh.intersect_packet(std::span<const Ray>(rays, n), live, std::span<Hit>(hits, n), coherent);
        const uint32_t blocked = bvh.occluded_packet(std::span<const Ray>(rays, n), live);
        for (int k = 0; k < n; ++k) {
            if (!(live >> k & 1u)) {
                EXPECT_FALSE(blocked >> k & 1u);
                EXPECT_FALSE(hits[k]) << "a dead lane was written";
                continue;
            }
            const Hit single = bvh.intersect(rays[k]);
            ASSERT_EQ(single.triangle, hits[k].triangle) << round << " " << k;
            EXPECT_EQ(std::bit_cast<uint32_t>(single.t), std::bit_cast<uint32_t>(hits[k].t));
            EXPECT_EQ(std::bit_cast<uint32_t>(single.u), std::bit_cast<uint32_t>(hits[k].u));
            EXPECT_EQ(std::bit_cast<uint32_t>(single.v), std::bit_cast<uint32_t>(hits[k].v));
            EXPECT_EQ(bvh.occluded(rays[k]), bool(blocked >> k & 1u));
            hits_seen += bool(single);
            blocked_seen += bool(blocked >> k & 1u);
        }
    }
    EXPECT_GT(hits_seen, 1000);
    EXPECT_GT(blocked_seen, 1000);
}

TEST(Bvh, ClosedBoxIsWatertight) {
    const TriangleMesh mesh = box(2.0f, vec3(0.0f));
    const Bvh bvh(mesh);
    Rng rng(8);
    for (int i = 0; i < 100000; ++i) {
        // aim at edges and corners on purpose: directions towards a random edge point
        const vec3 target = glm::round(vec3(rng.uniform(), rng.uniform(), rng.uniform()) * 2.0f - 1.0f);
        const vec3 jitter = vec3(rng.uniform(), rng.uniform(), rng.uniform()) * 1e-6f;
        const vec3 d = glm::normalize(target + jitter - vec3(0.1f, -0.05f, 0.02f));
        ASSERT_TRUE(bvh.intersect({vec3(0.1f, -0.05f, 0.02f), d})) << i;
    }
}

// Embree's fast traversal (which Bvh uses) is not watertight for rays aimed at shared edges, but
// rays that a renderer casts almost never pass that close to one: from inside the closed furnace
// sphere (1280 triangles), rays from random points in random directions, and rays on from their
// hits, all hit (measured: none of 4 M escaped; with one of the triangles gone, 785 of 800 k do).
TEST(Bvh, RaysFromInsideAClosedSphereStayInside) {
    const Scene scene = load_gltf(std::string(ML_SCENES_DIR) + "/furnace.gltf");
    const Bvh bvh(scene.mesh);
    const vec3 centre = scene.bounds.center();
    const float radius = 0.5f * max_component(scene.bounds.hi - scene.bounds.lo);
    Rng rng(21);
    int escaped = 0, rays = 0;
    for (int i = 0; i < 200000; ++i) {
        const vec3 start = centre + 0.9f * radius * sample_uniform_sphere(rng.uniform2()) * std::cbrt(rng.uniform());
        Ray ray{start, sample_uniform_sphere(rng.uniform2())};
        for (int bounce = 0; bounce < 4; ++bounce, ++rays) {
            const Hit hit = bvh.intersect(ray);
            if (!hit) {
                ++escaped;
                break;
            }
            const SurfacePoint sp = surface_point(scene.mesh, hit);
            const vec3 n = glm::dot(sp.geometric_normal, ray.direction) < 0.0f ? sp.geometric_normal : -sp.geometric_normal;
            vec3 d = sample_uniform_sphere(rng.uniform2());
            if (glm::dot(d, n) < 0.0f) d = -d;
            ray = {bvh.offset()(sp.position, n), d};
        }
    }
    EXPECT_LE(escaped, 2) << "of " << rays << " rays";
    EXPECT_GT(rays, 700000);
}

class BvhScale : public ::testing::TestWithParam<float> {};

TEST_P(BvhScale, OffsetLeavesTheSurfaceAndNoMore) {
    const float size = GetParam();
    // Far from the origin too: float spacing grows with the coordinates, the offset with it.
    for (const vec3 centre : {vec3(0.0f), vec3(3.0f * size, -2.0f * size, 5.0f * size)}) {
        const TriangleMesh mesh = box(size, centre);
        const Bvh bvh(mesh);
        Rng rng(2);
        int lost = 0;
        for (int i = 0; i < 20000; ++i) {
            // a camera ray from inside to a wall, then a bounce off it
            const vec3 origin = centre + (vec3(rng.uniform(), rng.uniform(), rng.uniform()) - 0.5f) * 0.5f * size;
            const Hit hit = bvh.intersect({origin, sample_uniform_sphere(rng.uniform2())});
            ASSERT_TRUE(hit);
            const SurfacePoint sp = surface_point(mesh, hit);
            vec3 n = sp.geometric_normal;
            if (glm::dot(n, origin - sp.position) < 0.0f) n = -n;  // the side the ray came from
            const vec3 out = Basis::from_normal(n).to_world(sample_cosine_hemisphere(rng.uniform2()));
            const vec3 start = bvh.offset()(sp.position, n);
            const Hit next = bvh.intersect({start, out});
            if (!next || next.triangle == hit.triangle || next.t < 1e-5f * size) ++lost;
            // the offset is tiny against the scene
            EXPECT_LT(glm::length(start - sp.position), 1e-4f * size * 10.0f);
        }
        EXPECT_EQ(lost, 0) << "size " << size;
    }
}

INSTANTIATE_TEST_SUITE_P(Scales, BvhScale, ::testing::Values(1e-4f, 1e-3f, 1.0f, 1e3f, 1e4f));

}  // namespace
}  // namespace ml
