// Imperfect shadow maps: the point pool and pull-push (gl/ism.h).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "gl/ism.h"
#include "scene/scene_features.h"

namespace ml {
namespace {

constexpr float kHole = std::numeric_limits<float>::max();

// Two tiles of 8 x 8 side by side: the left one sparse (a few points), the right one full.
TEST(PullPush, FillsEveryHoleOfASparseTileAndLeavesAFullTileUnchanged) {
    const int tile = 8, w = 16, h = 8;
    std::vector<float> d(size_t(w) * h, kHole);
    for (int y = 0; y < h; ++y)
        for (int x = tile; x < w; ++x) d[size_t(y) * w + x] = 1.0f + 0.01f * float(x + 8 * y);  // full, varied
    d[size_t(1) * w + 1] = 2.0f;  // the sparse tile: three points
    d[size_t(6) * w + 2] = 3.0f;
    d[size_t(4) * w + 6] = 4.0f;
    const std::vector<float> before = d;
    int levels = 0;
    const std::vector<float> pyramid = gl::pull_push(d, w, h, tile, levels);
    EXPECT_EQ(levels, 4);  // 8, 4, 2, 1
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const float v = d[size_t(y) * w + x];
            if (x >= tile) {
                EXPECT_EQ(v, before[size_t(y) * w + x]) << "full tile changed at " << x << "," << y;
            } else {
                EXPECT_LT(v, 1e37f) << "hole left at " << x << "," << y;
                EXPECT_GE(v, 2.0f);  // only the sparse tile's own values: nothing bleeds from the right
                EXPECT_LE(v, 4.0f);
            }
        }
    // the points themselves keep their values
    EXPECT_EQ(d[size_t(1) * w + 1], 2.0f);
    EXPECT_EQ(d[size_t(4) * w + 6], 4.0f);
    // the coarsest level of the sparse tile is the mean of its points
    const size_t coarsest = pyramid.size() - 2;  // 2 x 1 texels at the last level
    EXPECT_NEAR(pyramid[coarsest], 3.0f, 1e-5f);
}

TEST(PullPush, AnEmptyTileStaysEmpty) {
    std::vector<float> d(16 * 16, kHole);
    int levels = 0;
    gl::pull_push(d, 16, 16, 16, levels);
    for (float v : d) EXPECT_GE(v, 1e37f);
}

TEST(PullPush, RefusesTilesThatAreNotPowersOfTwo) {
    std::vector<float> d(12 * 12, 1.0f);
    int levels = 0;
    EXPECT_THROW(gl::pull_push(d, 12, 12, 12, levels), std::invalid_argument);
}

// Points follow the area: a big and a small quad get points in proportion, degenerate triangles none.
TEST(IsmPoints, AreaWeightedAndNoneOnDegenerateTriangles) {
    Scene s;
    s.materials.emplace_back();
    auto add = [&](vec3 a, vec3 b, vec3 c) {
        const auto base = uint32_t(s.mesh.positions.size());
        for (vec3 p : {a, b, c}) {
            s.mesh.positions.push_back(p);
            s.mesh.normals.push_back(vec3(0, 0, 1));
            s.mesh.uvs.push_back(vec2(0));
            s.bounds.extend(p);
        }
        s.mesh.triangles.push_back({base, base + 1, base + 2});
        s.mesh.material_ids.push_back(0);
    };
    add(vec3(0, 0, 0), vec3(3, 0, 0), vec3(0, 3, 0));    // area 4.5, x + y <= 3
    add(vec3(10, 0, 0), vec3(11, 0, 0), vec3(10, 1, 0)); // area 0.5
    add(vec3(5, 5, 0), vec3(6, 6, 0), vec3(7, 7, 0));    // collinear: no area
    s.features = compute_features(s);
    const gl::IsmPoints pts = gl::make_ism_points(s, 20000, 1);
    ASSERT_EQ(pts.count(), 20000u);
    size_t small = 0, degenerate = 0;
    for (size_t i = 0; i < pts.count(); ++i) {
        const float x = pts.xyz[3 * i], y = pts.xyz[3 * i + 1];
        small += x >= 10.0f;
        degenerate += x >= 5.0f && x <= 7.0f && std::abs(x - y) < 1e-6f;
    }
    EXPECT_EQ(degenerate, 0u);
    EXPECT_NEAR(double(small) / pts.count(), 0.1, 0.01);
}

}  // namespace
}  // namespace ml
