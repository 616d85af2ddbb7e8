// The SIMD lanes the path tracer shades with (core/lanes.h): each lane of a packet-wide routine
// gives what the scalar routine gives, to the bit, whichever other lanes are active; and the
// quarter-range sine and cosine agree with double-precision ones to an ulp or two.
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "core/lanes.h"
#include "core/rng.h"
#include "core/sampling.h"

namespace ml {
namespace {

using L = Lanes<kPacketLanes>;

int ulps_apart(float a, float b) {
    const auto ia = std::bit_cast<int32_t>(a), ib = std::bit_cast<int32_t>(b);
    return std::abs((ia < 0 ? int32_t(0x80000000) - ia : ia) - (ib < 0 ? int32_t(0x80000000) - ib : ib));
}

TEST(Lanes, RngLanesDrawWhatEachRngDraws) {
    Rng alone[kPacketLanes];
    RngLanes<kPacketLanes> lanes;
    for (int k = 0; k < kPacketLanes; ++k) {
        alone[k] = Rng(17 + k, 1000 * k);
        lanes.load(k, alone[k]);
    }
    Rng masks(5);
    for (int draw = 0; draw < 2000; ++draw) {
        const L::I m = L::from_bits(masks.next_u32());  // a random set of lanes draws
        const L::F u = lanes.uniform(m);
        for (int k = 0; k < kPacketLanes; ++k) {
            if (m[k]) {
                ASSERT_EQ(std::bit_cast<uint32_t>(alone[k].uniform()), std::bit_cast<uint32_t>(u[k])) << k;
            }
        }
    }
    for (int k = 0; k < kPacketLanes; ++k) {
        Rng back(0, 0);
        lanes.store(k, back);
        EXPECT_EQ(alone[k].next_u32(), back.next_u32()) << "lane " << k << " left its generator elsewhere";
    }
}

TEST(Lanes, SinCosQuarterWithinTwoUlps) {
    int worst = 0;
    for (int i = -100000; i <= 100000; ++i) {
        const float x = (kPi / 4.0f) * (i / 100000.0f);
        L::F s, c;
        L::sin_cos_quarter(L::splat(x), s, c);
        worst = std::max({worst, ulps_apart(s[0], float(std::sin(double(x)))), ulps_apart(c[0], float(std::cos(double(x))))});
    }
    EXPECT_LE(worst, 2);
}

TEST(Lanes, MaskBitsRoundTripAndSelect) {
    for (uint32_t b : {0u, 1u, 0x5u, (1u << kPacketLanes) - 1u}) {
        const L::I m = L::from_bits(b);
        EXPECT_EQ(L::bits(m), b);
        EXPECT_EQ(L::any(m), b != 0);
        uint32_t visited = 0;
        L::for_each(m, [&](int k) { visited |= 1u << k; });
        EXPECT_EQ(visited, b);
    }
    const L::F x = L::splat(-2.5f);
    EXPECT_EQ(L::abs(x)[0], 2.5f);
    EXPECT_EQ(L::copysign(L::splat(1.0f), L::splat(-0.0f))[0], -1.0f);
    EXPECT_FALSE(L::is_finite(L::splat(std::numeric_limits<float>::infinity()))[0]);
    EXPECT_FALSE(L::is_finite(L::splat(std::numeric_limits<float>::quiet_NaN()))[0]);
    EXPECT_TRUE(L::is_finite(L::splat(3.0e38f))[0]);
}

// Lane k of the packet-wide samplers is the scalar sampler's answer for lane k's numbers.
TEST(Lanes, GathersReadWhatEachLaneIndexes) {
    struct Record {
        float weight;
        vec3 point;
        uint32_t id;
    };
    std::vector<Record> records;
    std::vector<vec3> points;
    std::vector<uint32_t> ids;
    Rng rng(11);
    for (int i = 0; i < 97; ++i) {
        records.push_back({rng.uniform(), vec3(rng.uniform(), -rng.uniform(), float(i)), rng.next_u32()});
        points.push_back(records.back().point);
        ids.push_back(records.back().id);
    }
    for (int round = 0; round < 200; ++round) {
        L::I index;
        for (int k = 0; k < kPacketLanes; ++k) index[k] = int32_t(rng.next_u32() % records.size());
        const Vec3Lanes<kPacketLanes> p = Vec3Lanes<kPacketLanes>::gather(points.data(), index);
        const L::I id = L::gather_int(ids.data(), index);
        const L::F weight = L::gather_field(records.data(), offsetof(Record, weight), index);
        const L::I id_field = std::bit_cast<L::I>(L::gather_field(records.data(), offsetof(Record, id), index));
        for (int k = 0; k < kPacketLanes; ++k) {
            const Record& r = records[uint32_t(index[k])];
            ASSERT_EQ(p.lane(k), r.point) << "lane " << k;
            ASSERT_EQ(uint32_t(id[k]), r.id);
            ASSERT_EQ(weight[k], r.weight);
            ASSERT_EQ(uint32_t(id_field[k]), r.id);
        }
    }
}

TEST(Lanes, SamplersLaneByLaneEqualScalar) {
    const AliasTable table(std::vector<float>{0.5f, 3.0f, 0.0f, 1.25f, 2.0f});
    Rng rng(11);
    for (int round = 0; round < 500; ++round) {
        L::F u0, u1;
        for (int k = 0; k < kPacketLanes; ++k) u0[k] = rng.uniform(), u1[k] = rng.uniform();
        if (round == 0) u0[0] = 0.5f, u1[0] = 0.5f;  // the disc's centre
        const Vec3Lanes<kPacketLanes> w = sample_cosine_hemisphere<kPacketLanes>(u0, u1);
        L::F b1, b2, pmf;
        sample_triangle_barycentric<kPacketLanes>(u0, u1, b1, b2);
        L::I index;
        table.sample<kPacketLanes>(u0, index, pmf);
        for (int k = 0; k < kPacketLanes; ++k) {
            const vec3 scalar = sample_cosine_hemisphere({u0[k], u1[k]});
            EXPECT_EQ(std::bit_cast<uint32_t>(scalar.x), std::bit_cast<uint32_t>(w.x[k]));
            EXPECT_EQ(std::bit_cast<uint32_t>(scalar.y), std::bit_cast<uint32_t>(w.y[k]));
            EXPECT_EQ(std::bit_cast<uint32_t>(scalar.z), std::bit_cast<uint32_t>(w.z[k]));
            const vec2 b = sample_triangle_barycentric({u0[k], u1[k]});
            EXPECT_EQ(b.x, b1[k]);
            EXPECT_EQ(b.y, b2[k]);
            const AliasTable::Sample a = table.sample(u0[k]);
            EXPECT_EQ(a.index, uint32_t(index[k]));
            EXPECT_EQ(a.pmf, pmf[k]);
        }
    }
}

}  // namespace
}  // namespace ml
