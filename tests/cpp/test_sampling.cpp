// Chi-square tests of every warping routine in core/sampling.h against its pdf, the alias table
// against its weights, and the harness itself (tests/cpp/chi2.h) against closed forms.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <stdexcept>
#include <string>
#include <vector>

#include "chi2.h"
#include "core/low_discrepancy.h"
#include "core/rng.h"
#include "core/sampling.h"

namespace ml {
namespace {

constexpr double kAlpha = 0.01;      // significance of each gtest (Sidak-split over its chi2 tests)
constexpr float kOneMinus = 1.0f - 0x1p-24f;  // the largest value Rng::uniform returns

void log_result(const std::string& name, const chi2::Result& r) {
    std::printf("[ chi2     ] %-34s p = %.4f  chi2 = %8.2f  dof = %3d  mass = %.6f\n", name.c_str(), r.p_value,
                r.statistic, r.dof, r.pdf_mass);
}

chi2::SphereTest sphere_test(std::vector<double> bands, uint64_t seed) {
    chi2::SphereTest t;
    t.grid.band_edges = std::move(bands);
    t.seed = seed;
    return t;
}

// 1 - cos(theta) from +z, keeping its precision next to the pole where 1 - w.z is all round-off.
double one_minus_cos(vec3 w) {
    return w.z > 0.0f ? 0.5 * (double(w.x) * w.x + double(w.y) * w.y + sqr(1.0 - w.z)) : 1.0 - w.z;
}

bool is_unit(vec3 w) { return is_finite(w) && std::abs(glm::length(w) - 1.0f) < 1e-5f; }

// --- the harness ------------------------------------------------------------------------------

double factorial(int k) { return std::tgamma(k + 1.0); }

TEST(Chi2, IncompleteGammaMatchesClosedForms) {
    // Integer a: Q(n, x) = e^-x sum_{k<n} x^k / k!.  Half-integer a: Q(1/2, x) = erfc(sqrt x) and
    // Q(a + 1, x) = Q(a, x) + x^a e^-x / Gamma(a + 1). Both branches (series, continued fraction).
    for (int n : {1, 2, 5, 50})
        for (double x : {0.01, 0.7, 3.0, 40.0, 120.0}) {
            double sum = 0.0;
            for (int k = 0; k < n; ++k) sum += std::pow(x, k) / factorial(k);
            const double expected = std::exp(-x) * sum;
            EXPECT_NEAR(chi2::regularized_gamma_q(n, x), expected, 1e-12 + 1e-10 * expected) << n << " " << x;
        }
    for (double x : {0.01, 1.7, 9.0, 60.0}) {
        double q = std::erfc(std::sqrt(x)), a = 0.5;
        for (int step = 0; step < 12; ++step) {
            EXPECT_NEAR(chi2::regularized_gamma_q(a, x), q, 1e-12 + 1e-10 * q) << a << " " << x;
            q += std::exp(a * std::log(x) - x - std::lgamma(a + 1.0));
            a += 1.0;
        }
    }
    // chi^2 quantiles: 3.841459 (dof 1) and 18.307038 (dof 10) are the 95% points.
    EXPECT_NEAR(chi2::chi2_p_value(3.841458820694124, 1), 0.05, 1e-9);
    EXPECT_NEAR(chi2::chi2_p_value(18.307038053275146, 10), 0.05, 1e-9);
    EXPECT_EQ(chi2::chi2_p_value(0.0, 3), 1.0);
    EXPECT_EQ(chi2::chi2_p_value(5.0, 0), 0.0);  // no degrees of freedom: never a pass
    EXPECT_NEAR(chi2::sidak_alpha(0.01, 1), 0.01, 1e-15);
    EXPECT_NEAR(1.0 - std::pow(1.0 - chi2::sidak_alpha(0.01, 7), 7), 0.01, 1e-12);
}

TEST(Chi2, PearsonPoolsCellsExpectedBelowFive) {
    // Expected 1, 2, 3 pool into one cell of 6; 10 and 20 stay: 3 cells, dof 2.
    const std::vector<double> observed{1, 2, 3, 10, 20}, expected{1, 2, 3, 10, 20};
    const chi2::Result r = chi2::pearson(observed, expected);
    EXPECT_EQ(r.dof, 2);
    EXPECT_EQ(r.statistic, 0.0);
    // Pooled: (0 + 0 + 12 - 6)^2 / 6 = 6.
    const chi2::Result skewed = chi2::pearson({0, 0, 12, 10, 20}, expected);
    EXPECT_DOUBLE_EQ(skewed.statistic, 6.0);
    // A sample where the density integrates to zero rejects outright.
    const chi2::Result impossible = chi2::pearson({1, 99, 100}, {0, 100, 100});
    EXPECT_EQ(impossible.p_value, 0.0);
    // One cell says nothing: it must not pass.
    EXPECT_FALSE(chi2::pearson({100}, {100}).passed(kAlpha));
}

TEST(Chi2, QuadratureIntegratesKnownFunctions) {
    EXPECT_NEAR(chi2::integrate_1d([](double x) { return std::exp(x); }, 0.0, 2.0), std::expm1(2.0), 1e-9);
    EXPECT_NEAR(chi2::integrate_2d([](double x, double y) { return x * y * y; }, 0, 1, 0, 3), 4.5, 1e-9);
    chi2::SphereGrid hemi{{0, 0, 1}, chi2::equal_area_bands(10), 20};
    EXPECT_NEAR(chi2::integrate_sphere([](vec3 w) { return std::max(0.0f, w.z); }, hemi), kPi, 1e-5);
    // A sharp lobe about a tilted axis, on bands that follow it.
    const vec3 axis = glm::normalize(vec3(0.3f, -0.5f, 0.8f));
    const float n = 1e4f;
    chi2::SphereGrid lobe{axis, chi2::lobe_bands(16, 1.0 / (n + 1.0)), 20};
    const double mass = chi2::integrate_sphere(
        [&](vec3 w) {
            const vec3 d = w - axis;
            const double one_minus_cos = 0.5 * glm::dot(d, d);
            return one_minus_cos < 1.0 ? (n + 1.0) / (2.0 * kPi) * std::pow(1.0 - one_minus_cos, n) : 0.0;
        },
        lobe);
    EXPECT_NEAR(mass, 1.0, 1e-4);
}

// The harness must reject densities that are slightly wrong, or it proves nothing.
TEST(Chi2, RejectsSlightlyWrongDensities) {
    const chi2::DirectionSampler sphere = [](Rng& r) { return std::optional(sample_uniform_sphere(r.uniform2())); };
    auto tilted = [](vec3 w) { return kInvFourPi * (1.0 + 0.03 * w.z); };  // still integrates to 1
    auto scaled = [](vec3) { return 1.01 * kInvFourPi; };
    const chi2::Result a = chi2::test_sphere(sphere, tilted, sphere_test(chi2::equal_area_bands(10), 3));
    const chi2::Result b = chi2::test_sphere(sphere, scaled, sphere_test(chi2::equal_area_bands(10), 3));
    log_result("reject: tilted sphere pdf", a);
    log_result("reject: pdf scaled by 1.01", b);
    EXPECT_FALSE(a.passed(kAlpha)) << a.report;
    EXPECT_NEAR(a.pdf_mass, 1.0, 1e-6);
    EXPECT_FALSE(b.passed(kAlpha)) << b.report;
    EXPECT_NEAR(b.pdf_mass, 1.01, 1e-6);

    // A sampler that fails 1% of the time against a pdf that claims it never fails.
    const chi2::DirectionSampler lossy = [](Rng& r) -> std::optional<vec3> {
        const vec3 w = sample_uniform_sphere(r.uniform2());
        return r.uniform() < 0.01f ? std::nullopt : std::optional(w);
    };
    const chi2::Result c =
        chi2::test_sphere(lossy, [](vec3) { return kInvFourPi; }, sphere_test(chi2::equal_area_bands(10), 3));
    log_result("reject: 1% undeclared failures", c);
    EXPECT_FALSE(c.passed(kAlpha)) << c.report;

    chi2::RectTest rect;
    const chi2::Result d = chi2::test_rect([](Rng& r) { return std::optional(r.uniform2()); },
                                           [](vec2 p) { return 0.98 + 0.04 * p.x; }, rect);
    log_result("reject: rect pdf tilted 4%", d);
    EXPECT_FALSE(d.passed(kAlpha)) << d.report;

    const std::vector<double> pmf{0.25, 0.25, 0.25, 0.25};
    const chi2::Result e = chi2::test_discrete(
        [](Rng& r) { return std::optional(static_cast<uint32_t>(std::min(3.0f, r.uniform() * 3.96f))); }, pmf,
        1'000'000);
    log_result("reject: discrete, one cell 4% short", e);
    EXPECT_FALSE(e.passed(kAlpha)) << e.report;
}

// --- warps ------------------------------------------------------------------------------------

TEST(Sampling, ConcentricDiskChi2) {
    chi2::RectTest t;
    t.lo = vec2(-1.0f);
    t.hi = vec2(1.0f);
    const chi2::Result r = chi2::test_rect([](Rng& g) { return std::optional(sample_disk_concentric(g.uniform2())); },
                                           [](vec2 p) { return glm::dot(p, p) <= 1.0f ? kInvPi : 0.0f; }, t);
    log_result("concentric disc", r);
    EXPECT_TRUE(r.passed(kAlpha)) << r.report;
    EXPECT_NEAR(r.pdf_mass, 1.0, 1e-4);
    EXPECT_EQ(r.elsewhere, 0u);
}

TEST(Sampling, TriangleBarycentricChi2) {
    chi2::RectTest t;  // the unit square, of which the triangle b1 + b2 <= 1 is half
    const chi2::Result r =
        chi2::test_rect([](Rng& g) { return std::optional(sample_triangle_barycentric(g.uniform2())); },
                        [](vec2 b) { return b.x + b.y <= 1.0f ? 2.0 : 0.0; }, t);
    log_result("triangle barycentrics", r);
    EXPECT_TRUE(r.passed(kAlpha)) << r.report;
    EXPECT_NEAR(r.pdf_mass, 1.0, 1e-4);
    EXPECT_EQ(r.elsewhere, 0u);
}

TEST(Sampling, SphereAndHemisphereChi2) {
    struct Case {
        const char* name;
        vec3 (*sample)(vec2);
        double (*pdf)(vec3);
    };
    const Case cases[] = {
        {"uniform sphere", sample_uniform_sphere, [](vec3) { return double(pdf_uniform_sphere()); }},
        {"uniform hemisphere", sample_uniform_hemisphere,
         [](vec3 w) { return w.z >= 0.0f ? double(pdf_uniform_hemisphere()) : 0.0; }},
        {"cosine hemisphere", sample_cosine_hemisphere, [](vec3 w) { return double(pdf_cosine_hemisphere(w.z)); }},
    };
    const double alpha = chi2::sidak_alpha(kAlpha, 3);
    uint64_t seed = 10;
    for (const Case& c : cases) {
        const chi2::Result r = chi2::test_sphere([&](Rng& g) { return std::optional(c.sample(g.uniform2())); },
                                                 c.pdf, sphere_test(chi2::equal_area_bands(10), ++seed));
        log_result(c.name, r);
        EXPECT_TRUE(r.passed(alpha)) << c.name << "\n" << r.report;
        EXPECT_NEAR(r.pdf_mass, 1.0, 1e-4) << c.name;
        EXPECT_EQ(r.elsewhere, 0u) << c.name;
    }
}

TEST(Sampling, UniformConeChi2) {
    const float cos_maxes[] = {0.9999f, 0.99f, 0.7f, 0.0f, -0.6f, -1.0f};
    const double alpha = chi2::sidak_alpha(kAlpha, std::size(cos_maxes));
    uint64_t seed = 20;
    for (float cos_max : cos_maxes) {
        const chi2::Result r = chi2::test_sphere(
            [&](Rng& g) { return std::optional(sample_uniform_cone(g.uniform2(), cos_max)); },
            [&](vec3 w) { return one_minus_cos(w) <= 1.0 - double(cos_max) ? double(pdf_uniform_cone(cos_max)) : 0.0; },
            sphere_test(chi2::cap_bands(10, 1.0 - double(cos_max)), ++seed));
        log_result("uniform cone cos_max " + std::to_string(cos_max), r);
        EXPECT_TRUE(r.passed(alpha)) << cos_max << "\n" << r.report;
        EXPECT_NEAR(r.pdf_mass, 1.0, 1e-4) << cos_max;
        EXPECT_EQ(r.elsewhere, 0u) << cos_max;
    }
}

TEST(Sampling, PhongLobeChi2) {
    const float exponents[] = {0.0f, 1.0f, 10.0f, 100.0f, 1000.0f, 10000.0f};
    const double alpha = chi2::sidak_alpha(kAlpha, std::size(exponents));
    uint64_t seed = 30;
    for (float n : exponents) {
        const chi2::Result r =
            chi2::test_sphere([&](Rng& g) { return std::optional(sample_phong_lobe(g.uniform2(), n)); },
                              [&](vec3 w) { return double(pdf_phong_lobe(w.z, n)); },
                              sphere_test(chi2::lobe_bands(16, 1.0 / (n + 1.0)), ++seed));
        log_result("phong lobe n " + std::to_string(n), r);
        EXPECT_TRUE(r.passed(alpha)) << n << "\n" << r.report;
        EXPECT_NEAR(r.pdf_mass, 1.0, 1e-4) << n;
        EXPECT_EQ(r.elsewhere, 0u) << n;
    }
}

// u = 0 and u = 1 - 2^-24, the ends of Rng::uniform, in every combination.
TEST(Sampling, ExtremeUniformsStayInTheirDomains) {
    for (float ux : {0.0f, kOneMinus})
        for (float uy : {0.0f, kOneMinus}) {
            const vec2 u(ux, uy);
            SCOPED_TRACE(testing::Message() << "u = (" << ux << ", " << uy << ")");
            const vec2 d = sample_disk_concentric(u);
            EXPECT_TRUE(std::isfinite(d.x) && std::isfinite(d.y));
            EXPECT_LE(glm::length(d), 1.0f);
            const vec3 c = sample_cosine_hemisphere(u);
            EXPECT_TRUE(is_unit(c));
            EXPECT_GE(c.z, 0.0f);
            EXPECT_TRUE(is_unit(sample_uniform_sphere(u)));
            const vec3 h = sample_uniform_hemisphere(u);
            EXPECT_TRUE(is_unit(h));
            EXPECT_GT(h.z, 0.0f);
            for (float cos_max : {0.9999f, 0.5f, -1.0f}) {
                const vec3 w = sample_uniform_cone(u, cos_max);
                EXPECT_TRUE(is_unit(w)) << cos_max;
                EXPECT_GE(w.z, cos_max) << cos_max;
            }
            const vec2 b = sample_triangle_barycentric(u);
            EXPECT_GE(b.x, 0.0f);
            EXPECT_GE(b.y, 0.0f);
            EXPECT_LE(b.x + b.y, 1.0f);
            for (float n : {0.0f, 1.0f, 1e6f}) {
                const vec3 w = sample_phong_lobe(u, n);
                EXPECT_TRUE(is_unit(w)) << n;
                EXPECT_GE(w.z, 0.0f) << n;
                EXPECT_TRUE(std::isfinite(pdf_phong_lobe(w.z, n))) << n;
            }
        }
}

// --- alias table ------------------------------------------------------------------------------

std::vector<double> normalised(const std::vector<float>& w) {
    double total = 0.0;
    for (float x : w) total += x;
    std::vector<double> p;
    for (float x : w) p.push_back(x / total);
    return p;
}

// A point of a low-discrepancy sequence under a random shift or scramble drawn from `g`: uniform
// over the unit square, by chi-square.
template <class Point>
void expect_uniform_on_the_square(const char* name, Point point) {
    chi2::RectTest t;
    t.lo = vec2(0.0f);
    t.hi = vec2(1.0f);
    const chi2::Result r = chi2::test_rect([&](Rng& g) { return std::optional(point(g)); }, [](vec2) { return 1.0; }, t);
    log_result(name, r);
    EXPECT_TRUE(r.passed(kAlpha)) << r.report;
}

// A pixel's R2 points (core/low_discrepancy.h): each, under its random shift, uniform over the square ...
TEST(Sampling, R2PointUnderARandomShiftIsUniform) {
    expect_uniform_on_the_square("R2 point, random shift", [](Rng& g) {
        const uint32_t s = g.next_u32() % 4096;  // any point of the sequence
        return r2_point(s, g.uniform2());
    });
}

// ... and every prefix of one shift's sequence stratified: n points over an n-cell grid put at most
// two in a cell (independent uniforms put seven or eight in some cell at these counts).
TEST(Sampling, R2PrefixesAreStratified) {
    Rng shifts(7, 0);
    for (int trial = 0; trial < 100; ++trial) {
        const vec2 shift = shifts.uniform2();
        for (int side : {4, 8, 16, 32}) {
            std::vector<int> cells(size_t(side) * side, 0);
            int most = 0;
            for (int s = 0; s < side * side; ++s) {
                const vec2 u = r2_point(uint64_t(s), shift);
                ASSERT_TRUE(u.x >= 0.0f && u.x < 1.0f && u.y >= 0.0f && u.y < 1.0f);
                most = std::max(most, ++cells[size_t(int(u.y * side)) * side + int(u.x * side)]);
            }
            EXPECT_LE(most, 2) << side * side << " points, shift (" << shift.x << ", " << shift.y << ")";
        }
    }
    // far along the sequence too (a progressive render's later samples)
    EXPECT_LT(r2_point((uint64_t(1) << 40) - 1, vec2(0.9999999f)).x, 1.0f);
}

// A pixel's Sobol' (0,2)-points: each, under its random scramble, uniform over the square ...
TEST(Sampling, Sobol02PointUnderARandomScrambleIsUniform) {
    expect_uniform_on_the_square("Sobol (0,2) point, random scramble", [](Rng& g) {
        const uint32_t s = g.next_u32() % 4096;
        const uint32_t a = g.next_u32();
        return sobol02_point(s, uvec2(a, g.next_u32()));
    });
}

// ... and every prefix of 2^m points a (0,m,2)-net, scrambled or not: exactly one point in each box
// 2^-a x 2^-b with a + b = m (a progressive render's first 2^m samples, wherever it stopped before).
TEST(Sampling, Sobol02PrefixesAreNets) {
    Rng scrambles(11, 0);
    for (int trial = 0; trial < 20; ++trial) {
        const uint32_t a0 = trial == 0 ? 0u : scrambles.next_u32();
        const uvec2 scramble(a0, trial == 0 ? 0u : scrambles.next_u32());
        for (int m = 0; m <= 10; ++m) {
            const uint32_t n = 1u << m;
            for (uint32_t start = 0; start < 3 * n; start += n)  // also the second and third blocks of 2^m
                for (int a = 0; a <= m; ++a) {
                    const uint32_t cols = 1u << a, rows = 1u << (m - a);
                    std::vector<int> cells(n, 0);
                    for (uint32_t s = start; s < start + n; ++s) {
                        const vec2 u = sobol02_point(s, scramble);
                        ASSERT_TRUE(u.x >= 0.0f && u.x < 1.0f && u.y >= 0.0f && u.y < 1.0f);
                        ++cells[size_t(uint32_t(u.y * rows)) * cols + uint32_t(u.x * cols)];
                    }
                    for (int c : cells) ASSERT_EQ(c, 1) << "m " << m << ", boxes " << cols << " x " << rows;
                }
        }
    }
}

TEST(AliasTable, Chi2AgainstWeights) {
    std::vector<float> mixed;
    Rng rng(7);
    for (int i = 0; i < 64; ++i) mixed.push_back(i % 5 == 0 ? 0.0f : rng.uniform() * 10.0f);
    std::vector<float> dominant(200, 1.0f);
    dominant[17] = 1e4f;
    dominant[0] = dominant[199] = 0.0f;
    const std::vector<float> sets[] = {{1, 2, 3, 4}, {0, 1, 0, 0, 3}, mixed, dominant, {5}};
    const double alpha = chi2::sidak_alpha(kAlpha, std::size(sets) - 1);  // the 1-entry set has no dof
    uint64_t seed = 40;
    for (const auto& weights : sets) {
        const AliasTable table(weights);
        const chi2::Result r = chi2::test_discrete(
            [&](Rng& g) {
                const AliasTable::Sample s = table.sample(g.uniform());
                return s.pmf == table.pmf(s.index) ? std::optional(s.index) : std::nullopt;
            },
            normalised(weights), 1'000'000, ++seed);
        const std::vector<double>& counts = r.observed;
        EXPECT_EQ(r.elsewhere, 0u);  // no index out of range, and every sample's pmf is pmf(index)
        for (size_t i = 0; i < weights.size(); ++i)
            if (weights[i] == 0.0f) {
                EXPECT_EQ(counts[i], 0.0) << "zero weight " << i << " was drawn";
            }
        if (weights.size() == 1) {
            EXPECT_EQ(counts[0], 1e6);
            continue;
        }
        log_result("alias table, " + std::to_string(weights.size()) + " weights", r);
        EXPECT_TRUE(r.passed(alpha)) << r.report;
    }
}

// Sweeping u over a fine regular grid must reproduce the pmf to within the grid's resolution:
// a deterministic check of the table's construction, independent of any random numbers.
TEST(AliasTable, RegularSweepReproducesPmf) {
    const std::vector<float> weights{0.0f, 3.0f, 0.5f, 0.0f, 7.25f, 1e-3f, 2.0f, 0.0f};
    const AliasTable table(weights);
    const std::vector<double> pmf = normalised(weights);
    const int m = 1 << 20;
    std::vector<double> counts(weights.size(), 0.0);
    for (int k = 0; k < m; ++k) counts[table.sample((k + 0.5f) / m).index] += 1.0;
    for (size_t i = 0; i < weights.size(); ++i) {
        // Each index owns at most two intervals of u per cell: 2 n grid points of slack.
        EXPECT_NEAR(counts[i] / m, pmf[i], 2.0 * weights.size() / m + 1e-6) << i;
        EXPECT_NEAR(table.pmf(static_cast<uint32_t>(i)), pmf[i], 1e-7) << i;
    }
    EXPECT_NEAR(table.total_weight(), 12.751, 1e-6);
    EXPECT_EQ(table.size(), weights.size());
}

TEST(AliasTable, ExtremeUniformsNeverDrawZeroWeights) {
    std::vector<float> big(100000, 1.0f);
    big.front() = big.back() = 0.0f;
    const std::vector<float> sets[] = {{0, 1, 0}, {1, 0}, {0, 1}, {0, 0, 0, 2}, big};
    for (const auto& weights : sets) {
        const AliasTable table(weights);
        for (float u : {0.0f, 0x1p-24f, 0.5f, kOneMinus, 1.0f}) {
            const AliasTable::Sample s = table.sample(u);
            ASSERT_LT(s.index, weights.size()) << u;
            EXPECT_GT(weights[s.index], 0.0f) << "u = " << u << " drew zero weight " << s.index;
            EXPECT_EQ(s.pmf, table.pmf(s.index));
            EXPECT_GT(s.pmf, 0.0f);
        }
    }
}

TEST(AliasTable, RejectsInvalidWeights) {
    auto expect_invalid = [](const std::vector<float>& w, const char* what) {
        try {
            AliasTable table(w);
            ADD_FAILURE() << what << ": no exception";
        } catch (const std::invalid_argument& e) {
            EXPECT_NE(std::string(e.what()).find("AliasTable"), std::string::npos) << e.what();
        }
    };
    expect_invalid({}, "empty");
    expect_invalid({0.0f, 0.0f, 0.0f}, "all zero");
    expect_invalid({1.0f, -0.5f}, "negative");
    expect_invalid({1.0f, std::nanf("")}, "NaN");
    expect_invalid({1.0f, kInfinity}, "infinite");
    EXPECT_THROW(AliasTable().sample(0.5f), std::logic_error);
}

}  // namespace
}  // namespace ml
