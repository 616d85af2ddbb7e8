// The path tracer's packets: paths traced in lock step, segment by segment, in SIMD lanes, a lane
// taking the next path when its own ends, get exactly what each gets traced alone (radiance, AOVs,
// trace segments, the numbers left in its generator), for any number of paths, on scenes with
// glossy lobes, mirrors, textures, area lights and every kind of punctual light.
#include <gtest/gtest.h>

#include <bit>
#include <string>

#include "cpu/path_tracer.h"
#include "scene/gltf_loader.h"

namespace ml {
namespace {

bool same_bits(vec3 a, vec3 b) {
    return std::bit_cast<uint32_t>(a.x) == std::bit_cast<uint32_t>(b.x) &&
           std::bit_cast<uint32_t>(a.y) == std::bit_cast<uint32_t>(b.y) &&
           std::bit_cast<uint32_t>(a.z) == std::bit_cast<uint32_t>(b.z);
}

void expect_packets_equal_paths_alone(const Scene& scene, const std::string& name) {
    const Bvh bvh(scene.mesh);
    const LightSampler lights(scene);
    const MaterialTable materials(scene);
    const PinholeCamera camera(scene.default_camera(), 64, 48);
    for (const bool direct_only : {false, true}) {
        PathTracerSettings settings;
        settings.rr_depth = 2;  // Russian roulette early: lanes die at different depths
        settings.direct_only = direct_only;
        const PathTracer tracer(scene, bvh, lights, materials, settings);
        Rng pick(3);
        uint64_t nonzero = 0, lit_lanes = 0;
        for (int round = 0; round < 300; ++round) {
            // From one path to several lanes' worth: lanes whose paths end take new ones.
            constexpr int kMaxPaths = 3 * kPacketLanes + 1;
            const int n = 1 + round % kMaxPaths;
            const float px = pick.uniform() * 64.0f, py = pick.uniform() * 48.0f;
            PathTracer::PathSample paths[kMaxPaths];
            PathTracer::FirstHit first[kMaxPaths];
            PathTrace traces[kMaxPaths];
            const vec2 first_light(0.25f, 0.75f);
            for (int k = 0; k < n; ++k)
                paths[k] = {camera.ray(px + 0.01f * k, py), Rng(round, k), k % 2 ? &first_light : nullptr,
                            &first[k], &traces[k]};
            uint64_t packet_rays = 0, single_rays = 0;
            tracer.radiance(std::span<PathTracer::PathSample>(paths, n), packet_rays);
            for (int k = 0; k < n; ++k) {
                Rng rng(round, k);
                PathTracer::FirstHit alone_first;
                PathTrace alone_trace;
                const vec3 alone = tracer.radiance(camera.ray(px + 0.01f * k, py), rng, single_rays, &alone_first,
                                                   &alone_trace, k % 2 ? &first_light : nullptr);
                ASSERT_TRUE(same_bits(alone, paths[k].radiance)) << name << " round " << round << " lane " << k;
                EXPECT_EQ(rng.next_u32(), paths[k].rng.next_u32()) << "a lane drew other numbers";
                EXPECT_EQ(alone_first.hit, first[k].hit);
                EXPECT_TRUE(same_bits(alone_first.position, first[k].position));
                EXPECT_TRUE(same_bits(alone_first.albedo, first[k].albedo));
                ASSERT_EQ(alone_trace.segments.size(), traces[k].segments.size());
                for (size_t i = 0; i < alone_trace.segments.size(); ++i) {
                    EXPECT_EQ(alone_trace.segments[i].kind, traces[k].segments[i].kind);
                    EXPECT_TRUE(same_bits(alone_trace.segments[i].to, traces[k].segments[i].to));
                    EXPECT_TRUE(same_bits(alone_trace.segments[i].contribution, traces[k].segments[i].contribution));
                }
                nonzero += max_component(alone) > 0.0f;
                lit_lanes += 1;
            }
            EXPECT_EQ(single_rays, packet_rays);
        }
        EXPECT_GT(nonzero, lit_lanes / 4) << "too few paths carry light for the test to mean much";
    }
}

class PathPackets : public ::testing::TestWithParam<std::string> {};

TEST_P(PathPackets, EqualPathsTracedAlone) {
    expect_packets_equal_paths_alone(load_gltf(std::string(ML_SCENES_DIR) + "/" + GetParam()), GetParam());
}

// The lanes that leave the SIMD path: a textured material, a mirror, point and directional lights
// beside the area light.
TEST(PathPackets, EqualPathsTracedAloneWithTexturesMirrorsAndPunctualLights) {
    Scene scene = load_gltf(std::string(ML_SCENES_DIR) + "/cornell-glossy.gltf");
    Texture checker;
    checker.width = checker.height = 2;
    checker.texels = {vec4(1.0f), vec4(0.2f, 0.5f, 0.9f, 1.0f), vec4(0.9f, 0.4f, 0.1f, 1.0f), vec4(0.5f)};
    scene.textures.push_back(checker);
    bool mirror = false;
    for (Material& m : scene.materials) {
        if (m.name == "white") m.base_color_texture = 0;
        if (m.name == "gold") m.metallic = 1.0f, m.roughness = 0.0f, mirror = true;
    }
    ASSERT_TRUE(mirror);
    for (uint32_t v = 0; v < scene.mesh.uvs.size(); ++v) scene.mesh.uvs[v] = vec2(0.37f * v, 0.61f * v);
    PunctualLight point;
    point.position = scene.bounds.center();
    point.intensity = vec3(0.5f);
    PunctualLight sun;
    sun.type = PunctualLight::Type::directional;
    sun.direction = glm::normalize(vec3(0.3f, -1.0f, 0.2f));
    sun.intensity = vec3(0.2f);
    scene.lights = {point, sun};
    expect_packets_equal_paths_alone(scene, "cornell-glossy, textured, with a mirror and punctual lights");
}

INSTANTIATE_TEST_SUITE_P(Scenes, PathPackets,
                         ::testing::Values("cornell-box.gltf", "cornell-glossy.gltf", "cornell-spot.gltf"));

}  // namespace
}  // namespace ml
