// The Nusselt-disc core of Incremental Instant Radiosity (backend/src/incremental/): polygon-disc
// intersection areas against closed forms and a fine grid, Voronoi weights that sum to the disc's
// area for every kind of point set (random, duplicates, collinear, on the rim, 0 to 3 points, the
// cocircular square grid), the worst point, the largest empty circle against a brute-force grid
// search, Delaunay edges against properties every Delaunay triangulation has (nearest neighbours
// and Gabriel pairs are edges, no edge crosses another), and the disc-to-direction map's pdf is the
// cosine (chi-square).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "chi2.h"
#include "core/rng.h"
#include "core/sampling.h"
#include "incremental/disc_clip.h"
#include "incremental/disc_domain.h"
#include "incremental/nusselt.h"

namespace ml {
namespace {

constexpr double kPiD = 3.14159265358979323846;

std::vector<DiscVec> rect(double x0, double y0, double x1, double y1) {
    return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
}

// Area of (polygon ∩ disc) by the midpoint rule on an n x n grid over [-1, 1]^2 (convex polygon).
double grid_area(const std::vector<DiscVec>& poly, int n) {
    auto inside_poly = [&](double x, double y) {
        for (size_t i = 0; i < poly.size(); ++i) {
            const DiscVec a = poly[i], b = poly[(i + 1) % poly.size()];
            if ((b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x) < 0.0) return false;
        }
        return true;
    };
    const double h = 2.0 / n;
    double area = 0.0;
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
            const double x = -1.0 + (i + 0.5) * h, y = -1.0 + (j + 0.5) * h;
            if (x * x + y * y <= 1.0 && inside_poly(x, y)) area += h * h;
        }
    return area;
}

DiscVec random_disc_point(Rng& rng) {
    const vec2 p = sample_disk_concentric(rng.uniform2());
    return {p.x, p.y};
}

double weight_sum(const DiscTriangulation& t) {
    double sum = 0.0;
    for (const auto& c : t.voronoi_cells()) {
        EXPECT_GE(c.area, -1e-12) << c.id;
        sum += c.area;
    }
    return sum;
}

// --- polygon ∩ disc --------------------------------------------------------------------------------

TEST(IncrementalDiscClip, AreasMatchClosedForms) {
    EXPECT_NEAR(disc_polygon_area(rect(-2, -2, 2, 2)), kPiD, 1e-14);             // holds the disc
    EXPECT_NEAR(disc_polygon_area(rect(-0.5, -0.5, 0.5, 0.5)), 1.0, 1e-15);      // inside the disc
    EXPECT_NEAR(disc_polygon_area(rect(0, -3, 3, 3)), kPiD / 2, 1e-14);          // half disc
    EXPECT_NEAR(disc_polygon_area(rect(0.5, -3, 3, 3)), kPiD / 3 - std::sqrt(3.0) / 4, 1e-14);  // segment
    EXPECT_NEAR(disc_polygon_area(rect(1.0, -3, 3, 3)), 0.0, 1e-15);             // touches the rim
    EXPECT_NEAR(disc_polygon_area(rect(1.5, 1.5, 3, 3)), 0.0, 1e-15);            // outside
    EXPECT_NEAR(disc_polygon_area({{0, 0}, {3, 0}, {3, 3}}), kPiD / 8, 1e-14);   // a 45-degree sector
    // the inscribed square: its corners on the rim
    const double s = std::sqrt(0.5);
    EXPECT_NEAR(disc_polygon_area(rect(-s, -s, s, s)), 2.0, 1e-14);
    // clockwise: the negated area
    std::vector<DiscVec> cw = rect(0, -3, 3, 3);
    std::reverse(cw.begin(), cw.end());
    EXPECT_NEAR(disc_polygon_area(cw), -kPiD / 2, 1e-14);
    EXPECT_EQ(disc_polygon_area({{0, 0}, {1, 1}}), 0.0);  // not a polygon
}

TEST(IncrementalDiscClip, RandomConvexPolygonsMatchAFineGrid) {
    Rng rng(7);
    for (int trial = 0; trial < 24; ++trial) {
        // A random convex polygon: points on an ellipse around a random centre, in angle order.
        const double cx = 2.4 * rng.uniform() - 1.2, cy = 2.4 * rng.uniform() - 1.2;
        const double rx = 0.2 + 1.3 * rng.uniform(), ry = 0.2 + 1.3 * rng.uniform();
        const int n = 3 + int(rng.uniform() * 8);
        std::vector<double> angles(n);
        for (double& a : angles) a = 2 * kPiD * rng.uniform();
        std::sort(angles.begin(), angles.end());
        std::vector<DiscVec> poly;
        for (double a : angles) poly.push_back({cx + rx * std::cos(a), cy + ry * std::sin(a)});
        const double exact = disc_polygon_area(poly);
        const double grid = grid_area(poly, 800);
        // the midpoint rule's error lies along the boundary: well below perimeter * h / 2
        EXPECT_NEAR(exact, grid, 6e-3) << "trial " << trial;
        // the outline (chords for the arcs) has nearly that area, and never more
        const auto outline = disc_polygon_outline(poly, 0.01);
        double shoelace = 0.0;
        for (size_t i = 0; i < outline.size(); ++i) {
            const DiscVec a = outline[i], b = outline[(i + 1) % outline.size()];
            shoelace += 0.5 * (a.x * b.y - a.y * b.x);
        }
        EXPECT_LE(shoelace, exact + 1e-12);
        EXPECT_NEAR(shoelace, exact, 1e-4 + 1e-4 * exact) << "trial " << trial;
    }
}

// --- Voronoi weights -------------------------------------------------------------------------------

TEST(IncrementalDiscWeights, SumToPiForRandomSets) {
    Rng rng(11);
    for (int n : {1, 2, 3, 4, 5, 17, 64, 256, 1000}) {
        DiscTriangulation t;
        for (int i = 0; i < n; ++i) t.insert(uint32_t(i), random_disc_point(rng));
        EXPECT_EQ(t.size(), size_t(n));
        EXPECT_NEAR(weight_sum(t), kPiD, 1e-6 * kPiD) << n;
        EXPECT_NEAR(weight_sum(t), kPiD, 1e-11) << n;  // in fact to round-off
    }
}

TEST(IncrementalDiscWeights, ZeroToThreePointsHaveTheirClosedForms) {
    DiscTriangulation t;
    EXPECT_TRUE(t.voronoi_cells().empty());
    EXPECT_TRUE(t.delaunay_edges().empty());
    EXPECT_FALSE(t.worst().has_value());

    t.insert(5, {0.3, -0.2});  // one point owns the disc
    ASSERT_EQ(t.voronoi_cells().size(), 1u);
    EXPECT_NEAR(t.voronoi_cells()[0].area, kPiD, 1e-12);
    EXPECT_TRUE(t.delaunay_edges().empty());
    ASSERT_TRUE(t.worst().has_value());
    EXPECT_EQ(t.worst()->id, 5u);
    EXPECT_TRUE(std::isinf(t.worst()->shortest));

    DiscTriangulation two;  // bisector x = 0.25: a circular segment and the rest
    two.insert(1, {0.0, 0.0});
    two.insert(2, {0.5, 0.0});
    const auto cells = two.voronoi_cells();
    ASSERT_EQ(cells.size(), 2u);
    const double segment = std::acos(0.25) - 0.25 * std::sqrt(1.0 - 0.0625);
    EXPECT_NEAR(cells[1].area, segment, 1e-12);
    EXPECT_NEAR(cells[0].area, kPiD - segment, 1e-12);
    ASSERT_EQ(two.delaunay_edges().size(), 1u);

    DiscTriangulation three;  // symmetric about the centre: a third each
    for (int k = 0; k < 3; ++k)
        three.insert(uint32_t(k), {0.5 * std::cos(2 * kPiD * k / 3), 0.5 * std::sin(2 * kPiD * k / 3)});
    for (const auto& c : three.voronoi_cells()) EXPECT_NEAR(c.area, kPiD / 3, 1e-12);
    EXPECT_EQ(three.delaunay_edges().size(), 3u);
}

TEST(IncrementalDiscWeights, DuplicatesShareTheirCell) {
    DiscTriangulation t;
    for (uint32_t id = 0; id < 5; ++id) t.insert(id, {0.1, 0.2});  // five at one place
    EXPECT_EQ(t.size(), 5u);
    for (const auto& c : t.voronoi_cells()) EXPECT_NEAR(c.area, kPiD / 5, 1e-12);
    EXPECT_TRUE(t.delaunay_edges().empty());
    ASSERT_TRUE(t.worst().has_value());
    EXPECT_EQ(t.worst()->shortest, 0.0);
    EXPECT_EQ(t.worst()->id, 4u);  // ties go to the larger id
    // and mixed with others: the weights still sum to pi; a duplicate is the worst
    Rng rng(3);
    DiscTriangulation m;
    for (uint32_t i = 0; i < 40; ++i) m.insert(i, random_disc_point(rng));
    m.insert(100, m.point(7));
    m.insert(101, m.point(7));
    EXPECT_NEAR(weight_sum(m), kPiD, 1e-11);
    EXPECT_EQ(m.worst()->shortest, 0.0);
    const uint32_t w = m.worst()->id;
    EXPECT_TRUE(w == 7 || w == 100 || w == 101);
    const auto cells = m.voronoi_cells();
    double a7 = 0, a100 = 0;
    for (const auto& c : cells) {
        if (c.id == 7) a7 = c.area;
        if (c.id == 100) a100 = c.area;
    }
    EXPECT_EQ(a7, a100);
    // removing the duplicates gives back the cell to 7
    EXPECT_TRUE(m.remove(100));
    EXPECT_TRUE(m.remove(101));
    EXPECT_FALSE(m.remove(101));
    for (const auto& c : m.voronoi_cells())
        if (c.id == 7) {
            EXPECT_NEAR(c.area, 3 * a7, 1e-12);
        }
}

TEST(IncrementalDiscWeights, CollinearPointsAreSlabs) {
    // Points on a line: the cells are slabs between the bisectors; the weights are differences of
    // circular-segment areas, F(x) = area of the disc left of x.
    auto left_of = [](double x) {
        return x <= -1 ? 0.0 : x >= 1 ? kPiD : kPiD - (std::acos(x) - x * std::sqrt(1 - x * x));
    };
    const std::vector<double> xs = {-0.9, -0.5, -0.45, 0.0, 0.3, 0.95};
    for (double angle : {0.0, 0.7}) {  // along the x axis, and rotated
        DiscTriangulation t;
        const double c = std::cos(angle), s = std::sin(angle);
        for (size_t i = 0; i < xs.size(); ++i) t.insert(uint32_t(i), {xs[i] * c, xs[i] * s});
        const auto cells = t.voronoi_cells();
        for (size_t i = 0; i < xs.size(); ++i) {
            const double lo = i == 0 ? -1.0 : 0.5 * (xs[i - 1] + xs[i]);
            const double hi = i + 1 == xs.size() ? 1.0 : 0.5 * (xs[i] + xs[i + 1]);
            EXPECT_NEAR(cells[i].area, left_of(hi) - left_of(lo), 1e-12) << i;
        }
        EXPECT_EQ(t.delaunay_edges().size(), xs.size() - 1);  // consecutive points only
        // a line that misses the centre: still slabs, still pi in all
        DiscTriangulation off;
        for (size_t i = 0; i < xs.size(); ++i)
            off.insert(uint32_t(i), {xs[i] * 0.8 * c - 0.3 * s, xs[i] * 0.8 * s + 0.3 * c});
        EXPECT_NEAR(weight_sum(off), kPiD, 1e-11);
        EXPECT_EQ(off.delaunay_edges().size(), xs.size() - 1);
    }
}

TEST(IncrementalDiscWeights, RimPointsAndCocircularGrids) {
    // Eight points on the rim and one at the centre: symmetric cells, pi in all.
    DiscTriangulation t;
    for (int k = 0; k < 8; ++k) t.insert(uint32_t(k), {std::cos(kPiD * k / 4), std::sin(kPiD * k / 4)});
    t.insert(8, {0.0, 0.0});
    const auto cells = t.voronoi_cells();
    EXPECT_NEAR(weight_sum(t), kPiD, 1e-12);
    for (int k = 1; k < 8; ++k) EXPECT_NEAR(cells[k].area, cells[0].area, 1e-12);
    // The regular octagon of the centre's cell has its inradius 0.5: area 8 * 0.25 * tan(pi/8).
    EXPECT_NEAR(cells[8].area, 2.0 * std::tan(kPiD / 8), 1e-12);
    // A square grid (every four neighbours cocircular) and points pushed just outside the rim.
    DiscTriangulation g;
    uint32_t id = 0;
    for (int i = -6; i <= 6; ++i)
        for (int j = -6; j <= 6; ++j)
            if (i * i + j * j <= 36) g.insert(id++, {i / 6.0, j / 6.0});
    g.insert(id++, {1.0 + 1e-13, 0.0});  // round-off outside: moved onto the rim
    EXPECT_NEAR(weight_sum(g), kPiD, 1e-11);
    for (const auto& c : g.voronoi_cells()) EXPECT_LE(std::hypot(g.point(c.id).x, g.point(c.id).y), 1.0);
}

TEST(IncrementalDiscWeights, InsertMovesAndRemovesKeepTheSum) {
    Rng rng(5);
    DiscTriangulation t;
    for (uint32_t i = 0; i < 100; ++i) t.insert(i, random_disc_point(rng));
    for (int step = 0; step < 200; ++step) {
        const uint32_t id = uint32_t(rng.uniform() * 150);
        if (rng.uniform() < 0.5) t.remove(id);
        else t.insert(id, random_disc_point(rng));  // a present id moves
    }
    EXPECT_NEAR(weight_sum(t), kPiD, 1e-11);
    EXPECT_EQ(t.voronoi_cells().size(), t.size());
    EXPECT_EQ(t.ids().size(), t.size());
    EXPECT_THROW(t.point(100000), std::out_of_range);
    EXPECT_THROW(t.insert(1, {std::nan(""), 0.0}), std::invalid_argument);
}

// --- the worst point and the best spot -------------------------------------------------------------

TEST(IncrementalDiscWorst, IsAnEndOfTheShortestEdge) {
    Rng rng(13);
    for (int trial = 0; trial < 20; ++trial) {
        DiscTriangulation t;
        std::vector<DiscVec> p;
        for (uint32_t i = 0; i < 60; ++i) {
            p.push_back(random_disc_point(rng));
            t.insert(i, p.back());
        }
        // brute force: the closest pair (which is always a Delaunay edge)
        double best = 1e9;
        uint32_t a = 0, b = 0;
        for (uint32_t i = 0; i < p.size(); ++i)
            for (uint32_t j = i + 1; j < p.size(); ++j) {
                const double d = std::hypot(p[i].x - p[j].x, p[i].y - p[j].y);
                if (d < best) best = d, a = i, b = j;
            }
        const auto w = t.worst();
        ASSERT_TRUE(w.has_value());
        EXPECT_NEAR(w->shortest, best, 1e-12);
        EXPECT_TRUE(w->id == a || w->id == b);
        // of the two, the one whose second-shortest edge is shorter (the more crowded one)
        auto second = [&](uint32_t i) {
            double l1 = 1e9, l2 = 1e9;
            for (const auto& e : t.delaunay_edges())
                if (e.a == i || e.b == i) {
                    const double l = std::hypot(e.pa.x - e.pb.x, e.pa.y - e.pb.y);
                    if (l < l1) l2 = l1, l1 = l;
                    else if (l < l2) l2 = l;
                }
            return l2;
        };
        EXPECT_EQ(w->id, second(a) < second(b) ? a : b);
        EXPECT_NEAR(w->second, std::min(second(a), second(b)), 1e-12);
    }
}

// The largest empty circle's centre by brute force: the best of a fine polar grid of the disc
// (rim included). The exact answer can only be better, by at most the grid's covering radius.
struct Brute {
    double radius = -1.0;
    DiscVec point;
};
Brute brute_best(const std::vector<DiscVec>& pts, int rings, int sectors) {
    Brute best;
    auto score = [&](DiscVec x) {
        double d = std::numeric_limits<double>::infinity();
        for (const DiscVec& p : pts) d = std::min(d, std::hypot(x.x - p.x, x.y - p.y));
        if (d > best.radius) best = {d, x};
    };
    score({0.0, 0.0});
    for (int i = 1; i <= rings; ++i)
        for (int j = 0; j < sectors; ++j) {
            const double r = double(i) / rings, a = 2 * kPiD * j / sectors;
            score({r * std::cos(a), r * std::sin(a)});
        }
    return best;
}

TEST(IncrementalDiscBest, MatchesABruteForceGridSearch) {
    Rng rng(17);
    constexpr int kRings = 150, kSectors = 900;
    // covering radius of the polar grid: half a ring step, and half the outer ring's arc step
    const double tol = std::hypot(0.5 / kRings, kPiD / kSectors) + 1e-9;
    int boundary = 0, interior = 0;
    for (int trial = 0; trial < 18; ++trial) {
        const int n = 1 + trial % 9 + (trial / 9) * 25;
        DiscTriangulation t;
        std::vector<DiscVec> p;
        for (int i = 0; i < n; ++i) {
            // some sets crowd one side, so that the best spot lies on the rim
            DiscVec q = random_disc_point(rng);
            if (trial % 3 == 0) q = {0.5 * q.x + 0.4, 0.5 * q.y};
            p.push_back(q);
            t.insert(uint32_t(i), q);
        }
        if (trial % 3 == 1)  // others have a ring along the rim, so that it lies inside
            for (int k = 0; k < 40; ++k) {
                const double a = 2 * kPiD * (k + 0.5 * rng.uniform()) / 40;
                p.push_back({0.97 * std::cos(a), 0.97 * std::sin(a)});
                t.insert(uint32_t(n + k), p.back());
            }
        const auto spot = t.best_spot();
        const Brute brute = brute_best(p, kRings, kSectors);
        EXPECT_LE(std::hypot(spot.point.x, spot.point.y), 1.0 + 1e-15);
        // its radius is its true distance to the nearest point
        double nearest = 1e9;
        for (const DiscVec& q : p) nearest = std::min(nearest, std::hypot(spot.point.x - q.x, spot.point.y - q.y));
        EXPECT_NEAR(spot.radius, nearest, 1e-12);
        EXPECT_GE(spot.radius, brute.radius - 1e-12) << "n " << n;  // no grid point does better
        EXPECT_LE(spot.radius, brute.radius + tol) << "n " << n;
        (std::hypot(spot.point.x, spot.point.y) > 1.0 - 1e-9 ? boundary : interior)++;
    }
    EXPECT_GT(boundary, 0);  // both kinds of answer were exercised
    EXPECT_GT(interior, 0);
}

TEST(IncrementalDiscBest, DegenerateSets) {
    DiscTriangulation t;
    auto s = t.best_spot();  // nothing yet: the centre, the spot's axis
    EXPECT_EQ(s.point.x, 0.0);
    EXPECT_EQ(s.point.y, 0.0);
    EXPECT_TRUE(std::isinf(s.radius));
    t.insert(0, {0.5, 0.0});  // one point: the opposite rim point
    s = t.best_spot();
    EXPECT_NEAR(s.point.x, -1.0, 1e-15);
    EXPECT_NEAR(s.point.y, 0.0, 1e-15);
    EXPECT_NEAR(s.radius, 1.5, 1e-15);
    DiscTriangulation c;  // one at the centre: any rim point, at 1
    c.insert(0, {0.0, 0.0});
    EXPECT_NEAR(c.best_spot().radius, 1.0, 1e-15);
    // two and three points, collinear points and duplicates, against the grid search
    Rng rng(23);
    const std::vector<std::vector<DiscVec>> sets = {
        {{0.2, 0.1}, {-0.3, 0.4}},
        {{0.2, 0.1}, {-0.3, 0.4}, {0.0, -0.6}},
        {{-0.8, -0.8 * 0.5}, {-0.2, -0.1}, {0.4, 0.2}, {0.9, 0.45}},  // collinear
        {{0.3, 0.3}, {0.3, 0.3}, {0.3, 0.3}},                         // duplicates
        {{1.0, 0.0}, {0.0, 1.0}, {-1.0, 0.0}},                        // on the rim
    };
    for (const auto& set : sets) {
        DiscTriangulation d;
        for (size_t i = 0; i < set.size(); ++i) d.insert(uint32_t(i), set[i]);
        const Brute brute = brute_best(set, 300, 1800);
        EXPECT_GE(d.best_spot().radius, brute.radius - 1e-12);
        EXPECT_LE(d.best_spot().radius, brute.radius + 3e-3);
    }
}

TEST(IncrementalDiscBest, KeptCandidatesAgreeWithAFreshSearch) {
    // best_spot keeps its candidates across insertions (and rebuilds them after a removal): after
    // any mix of insertions, removals and queries it agrees with a triangulation built afresh.
    Rng rng(37);
    DiscTriangulation t;
    std::vector<std::pair<uint32_t, DiscVec>> alive;
    for (uint32_t step = 0; step < 300; ++step) {
        const float u = rng.uniform();
        if (u < 0.5f || alive.size() < 3) {
            const DiscVec p = u < 0.25f ? t.best_spot().point : random_disc_point(rng);
            t.insert(step, p);
            alive.push_back({step, p});
        } else if (u < 0.6f) {
            const size_t k = size_t(rng.uniform() * alive.size()) % alive.size();
            EXPECT_TRUE(t.remove(alive[k].first));
            alive.erase(alive.begin() + long(k));
        }
        if (step % 10 == 0) {
            DiscTriangulation fresh;
            for (const auto& [id, p] : alive) fresh.insert(id, p);
            EXPECT_NEAR(t.best_spot().radius, fresh.best_spot().radius, 1e-12) << step;
        }
    }
}

TEST(IncrementalDiscBest, GreedyFillingSpreadsPointsEvenly) {
    // Adding points at the best spot, one after another (the farthest-point sequence): every new
    // point is at least the final covering radius from all others, so the point set is spread:
    // no Delaunay edge shorter than the last empty-circle radius, and near-equal weights.
    DiscTriangulation t;
    double last = 0.0;
    for (uint32_t i = 0; i < 256; ++i) {
        const auto s = t.best_spot();
        last = s.radius;
        t.insert(i, s.point);
    }
    EXPECT_GE(t.worst()->shortest, last - 1e-12);
    EXPECT_LT(t.best_spot().radius, t.worst()->shortest + 1e-12);  // greedy filling is stable
    double lo = 1e9, hi = 0.0;
    for (const auto& c : t.voronoi_cells()) lo = std::min(lo, c.area), hi = std::max(hi, c.area);
    EXPECT_LT(hi / lo, 6.0);  // rim cells are clipped; interior cells are within a small factor
    EXPECT_NEAR(weight_sum(t), kPiD, 1e-11);
}

// --- Delaunay edges --------------------------------------------------------------------------------

bool segments_cross(DiscVec a, DiscVec b, DiscVec c, DiscVec d) {  // proper crossing only
    auto orient = [](DiscVec p, DiscVec q, DiscVec r) { return (q.x - p.x) * (r.y - p.y) - (q.y - p.y) * (r.x - p.x); };
    const double o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
    return ((o1 > 0 && o2 < 0) || (o1 < 0 && o2 > 0)) && ((o3 > 0 && o4 < 0) || (o3 < 0 && o4 > 0));
}

TEST(IncrementalDiscDelaunay, HasTheEdgesEveryDelaunayTriangulationHas) {
    Rng rng(29);
    std::vector<DiscVec> p;
    DiscTriangulation t;
    for (uint32_t i = 0; i < 120; ++i) {
        p.push_back(random_disc_point(rng));
        t.insert(i, p.back());
    }
    const auto edges = t.delaunay_edges();
    auto has = [&](uint32_t a, uint32_t b) {
        for (const auto& e : edges)
            if ((e.a == a && e.b == b) || (e.a == b && e.b == a)) return true;
        return false;
    };
    for (uint32_t i = 0; i < p.size(); ++i) {
        uint32_t nn = i == 0 ? 1 : 0;
        for (uint32_t j = 0; j < p.size(); ++j)
            if (j != i && std::hypot(p[i].x - p[j].x, p[i].y - p[j].y) < std::hypot(p[i].x - p[nn].x, p[i].y - p[nn].y))
                nn = j;
        EXPECT_TRUE(has(i, nn)) << "nearest neighbour " << i << " " << nn;
        for (uint32_t j = i + 1; j < p.size(); ++j) {  // Gabriel: the circle on i-j as diameter is empty
            const DiscVec m{0.5 * (p[i].x + p[j].x), 0.5 * (p[i].y + p[j].y)};
            const double r = 0.5 * std::hypot(p[i].x - p[j].x, p[i].y - p[j].y);
            bool empty = true;
            for (uint32_t k = 0; k < p.size() && empty; ++k)
                if (k != i && k != j && std::hypot(p[k].x - m.x, p[k].y - m.y) < r * (1 - 1e-9)) empty = false;
            if (empty) {
                EXPECT_TRUE(has(i, j)) << "Gabriel pair " << i << " " << j;
            }
        }
    }
    for (size_t a = 0; a < edges.size(); ++a)  // planar
        for (size_t b = a + 1; b < edges.size(); ++b)
            EXPECT_FALSE(segments_cross(edges[a].pa, edges[a].pb, edges[b].pa, edges[b].pb));
    // Euler: a triangulation of n points with h on the hull has 3n - 3 - h edges
    EXPECT_GE(edges.size(), 2 * p.size() - 3);
    EXPECT_LE(edges.size(), 3 * p.size() - 6);
}

// --- the Nusselt map -------------------------------------------------------------------------------

TEST(IncrementalNusselt, UniformDiscPointsAreCosineDistributedDirections) {
    const vec3 axis = glm::normalize(vec3(0.3f, -0.5f, 0.8f));
    const Basis frame = Basis::from_normal(axis);
    chi2::SphereTest test;
    test.grid.axis = axis;
    test.grid.band_edges = chi2::equal_area_bands(12);
    test.samples = 500'000;
    test.seed = 9;
    const auto cosine = [axis](vec3 w) { return double(nusselt_direction_pdf(glm::dot(w, axis))); };
    const chi2::Result r = chi2::test_sphere(
        [&](Rng& g) { return std::optional(disc_to_direction(frame, sample_disk_concentric(g.uniform2()))); }, cosine,
        test);
    std::printf("[ chi2     ] nusselt map  p = %.4f  chi2 = %.2f  dof = %d\n", r.p_value, r.statistic, r.dof);
    EXPECT_TRUE(r.passed(0.005)) << r.report;
    EXPECT_NEAR(r.pdf_mass, 1.0, 1e-4);
    // The test can fail: disc points with the radius stretched (r -> sqrt r, no longer uniform in
    // the disc) are not cosine-distributed directions.
    const chi2::Result wrong = chi2::test_sphere(
        [&](Rng& g) {
            vec2 p = sample_disk_concentric(g.uniform2());
            const float len = glm::length(p);
            if (len > 0.0f) p *= std::sqrt(len) / len;
            return std::optional(disc_to_direction(frame, p));
        },
        cosine, test);
    EXPECT_FALSE(wrong.passed(0.005)) << wrong.report;
}

TEST(IncrementalNusselt, MapsRoundTripAndStayFinite) {
    const Basis frame = Basis::from_normal(glm::normalize(vec3(-0.2f, 0.9f, 0.1f)));
    Rng rng(31);
    for (int i = 0; i < 1000; ++i) {
        const vec2 p = sample_disk_concentric(rng.uniform2());
        const vec3 w = disc_to_direction(frame, p);
        EXPECT_NEAR(glm::length(w), 1.0f, 1e-6f);
        float cos_theta = 0.0f;
        const vec2 q = direction_to_disc(frame, w, &cos_theta);
        EXPECT_NEAR(q.x, p.x, 2e-6f);
        EXPECT_NEAR(q.y, p.y, 2e-6f);
        EXPECT_GE(cos_theta, 0.0f);
    }
    // the rim and (round-off) beyond it: grazing directions, no NaN
    for (vec2 p : {vec2(1.0f, 0.0f), vec2(0.0f, -1.0f), vec2(1.0f + 1e-6f, 0.0f), vec2(3.0f, 4.0f)}) {
        const vec3 w = disc_to_direction(frame, p);
        EXPECT_TRUE(is_finite(w));
        EXPECT_NEAR(glm::dot(w, frame.n), 0.0f, 1e-3f);
    }
    // a direction behind the spot reports cos <= 0
    float c = 1.0f;
    direction_to_disc(frame, -frame.n, &c);
    EXPECT_LT(c, 0.0f);
}

}  // namespace
}  // namespace ml
