// The only translation unit that includes CGAL (see disc_domain.h).
//
// Kernel: Exact_predicates_inexact_constructions_kernel. What decides the triangulation's
// combinatorics (orientation and in-circle tests) is evaluated exactly (filtered interval
// arithmetic, falling back to exact numbers), so duplicate, collinear and cocircular points never
// corrupt it; what is built from it (circumcentres, areas, distances) is double precision, where
// rounding only moves a weight by ~1e-15. Exact constructions would buy nothing here: the weights
// go into float VPL powers.
//
// Four far "sentinel" sites at distance 4 from the centre close every Voronoi cell of a real point
// (all real points lie strictly inside the sentinels' hull, so every cell is bounded and every
// edge between real points has two finite faces) without changing any cell inside the disc: for x
// and a real point p in the unit disc |x - p| <= 2, while |x - s| >= 3 for a sentinel s, so no
// sentinel is ever the nearest site of a point of the disc. The same argument keeps the faces that
// touch a sentinel from having a circumcentre in the disc, and bounds the circumradius of every
// Delaunay face (its empty circle may not swallow a sentinel): no far-off Voronoi vertex, even
// for nearly collinear points, and no one-dimensional triangulation for collinear ones.
#include "incremental/disc_domain.h"

#include <CGAL/Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <queue>
#include <stdexcept>
#include <string>
#include <tuple>

namespace ml {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;

struct VertexInfo {
    std::vector<uint32_t> ids;  // the points at this location, in insertion order
    bool sentinel = false;
};

using VertexBase = CGAL::Triangulation_vertex_base_with_info_2<VertexInfo, Kernel>;
using FaceBase = CGAL::Triangulation_face_base_2<Kernel>;
using Tds = CGAL::Triangulation_data_structure_2<VertexBase, FaceBase>;
using Delaunay = CGAL::Delaunay_triangulation_2<Kernel, Tds>;
using Point = Kernel::Point_2;
using VertexHandle = Delaunay::Vertex_handle;
using FaceHandle = Delaunay::Face_handle;

constexpr double kSentinelRadius = 4.0;
constexpr double kInf = std::numeric_limits<double>::infinity();

DiscVec vec(const Point& p) { return {CGAL::to_double(p.x()), CGAL::to_double(p.y())}; }
double length(DiscVec a) { return std::hypot(a.x, a.y); }
double distance(DiscVec a, DiscVec b) { return std::hypot(a.x - b.x, a.y - b.y); }

}  // namespace

struct DiscTriangulation::Impl {
    Delaunay dt;
    std::map<uint32_t, VertexHandle> vertex_of;  // by id

    Impl() {
        const double r = kSentinelRadius;
        for (const Point& p : {Point(r, 0), Point(0, r), Point(-r, 0), Point(0, -r)})
            dt.insert(p)->info().sentinel = true;
    }

    bool real(VertexHandle v) const { return !dt.is_infinite(v) && !v->info().sentinel; }

    // The best-spot candidates (see best_spot), each with an upper bound of its distance to the
    // nearest point: the Voronoi vertices in the disc, the rim crossings of Voronoi edges between
    // real points, and every point's opposite rim point (the farthest rim point from it: the
    // maximum along an arc of its cell when the arc holds it). The maximum of the distance to the
    // nearest point over a cell (convex) clipped to the disc lies at one of these. Insertions add
    // the candidates of the faces they make (all incident to the new vertex) and keep the heap;
    // a removal marks it for a rebuild.
    struct Candidate {
        double bound;
        uint64_t order;  // ties: the earlier candidate first, deterministically
        DiscVec x;
        bool operator<(const Candidate& o) const { return bound < o.bound || (bound == o.bound && order > o.order); }
    };
    std::priority_queue<Candidate> heap;
    uint64_t pushed = 0;
    bool heap_valid = false;

    void push(DiscVec x, DiscVec site) {
        const double r = length(x);
        if (!(r <= 1.0)) {
            if (!(r <= 1.0 + 1e-12)) return;
            x = {x.x / r, x.y / r};
        }
        heap.push({distance(x, site), pushed++, x});
    }
    void push_face(FaceHandle f) {
        if (dt.is_infinite(f) || !real(f->vertex(0)) || !real(f->vertex(1)) || !real(f->vertex(2))) return;
        const DiscVec c = vec(dt.circumcenter(f));
        if (c.x * c.x + c.y * c.y <= 1.0) push(c, vec(f->vertex(0)->point()));
    }
    // The dual segment of edge (f, i) between the circumcentres of its two faces, where it crosses
    // the rim: |a + t (b - a)| = 1 for t in [0, 1].
    void push_edge(FaceHandle f, int i) {
        const VertexHandle p = f->vertex(Delaunay::cw(i)), q = f->vertex(Delaunay::ccw(i));
        if (!real(p) || !real(q)) return;
        const FaceHandle g = f->neighbor(i);
        if (dt.is_infinite(f) || dt.is_infinite(g)) return;
        const DiscVec a = vec(dt.circumcenter(f)), b = vec(dt.circumcenter(g));
        const DiscVec d{b.x - a.x, b.y - a.y};
        const double A = d.x * d.x + d.y * d.y, B = a.x * d.x + a.y * d.y, C = a.x * a.x + a.y * a.y - 1.0;
        const double disc = B * B - A * C;
        if (!(A > 0.0) || disc < 0.0) return;
        const double s = std::sqrt(disc);
        for (double t : {(-B - s) / A, (-B + s) / A})
            if (t >= 0.0 && t <= 1.0) {
                const DiscVec x{a.x + t * d.x, a.y + t * d.y};
                const double r = length(x);
                if (r > 0.0) push({x.x / r, x.y / r}, vec(p->point()));
            }
    }
    void push_antipode(VertexHandle v) {
        const DiscVec p = vec(v->point());
        const double r = length(p);
        push(r > 0.0 ? DiscVec{-p.x / r, -p.y / r} : DiscVec{1.0, 0.0}, p);
    }
    void push_around(VertexHandle v) {
        Delaunay::Face_circulator fc = dt.incident_faces(v), done = fc;
        if (fc != nullptr) do {
                push_face(fc);
                for (int i = 0; i < 3; ++i) push_edge(fc, i);
            } while (++fc != done);
        push_antipode(v);
    }
    void rebuild() {
        heap = {};
        for (auto f = dt.finite_faces_begin(); f != dt.finite_faces_end(); ++f) push_face(f);
        for (auto e = dt.finite_edges_begin(); e != dt.finite_edges_end(); ++e) push_edge(e->first, e->second);
        for (auto v = dt.finite_vertices_begin(); v != dt.finite_vertices_end(); ++v)
            if (!v->info().sentinel) push_antipode(v);
        heap_valid = true;
    }

    // The Voronoi cell of real vertex v: the circumcentres of its faces, counter-clockwise (every
    // face around a real vertex is finite: see the sentinels above).
    std::vector<DiscVec> cell(VertexHandle v) const {
        std::vector<DiscVec> polygon;
        Delaunay::Face_circulator fc = dt.incident_faces(v), done = fc;
        if (fc == nullptr) return polygon;
        do {
            polygon.push_back(vec(dt.circumcenter(fc)));
        } while (++fc != done);
        return polygon;
    }
};

DiscTriangulation::DiscTriangulation() : impl_(std::make_unique<Impl>()) {}
DiscTriangulation::~DiscTriangulation() = default;
DiscTriangulation::DiscTriangulation(DiscTriangulation&&) noexcept = default;
DiscTriangulation& DiscTriangulation::operator=(DiscTriangulation&&) noexcept = default;

void DiscTriangulation::insert(uint32_t id, DiscVec p) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) throw std::invalid_argument("disc point is not finite");
    const double r = length(p);
    if (r > 1.0) p = {p.x / r, p.y / r};
    remove(id);
    const size_t before = impl_->dt.number_of_vertices();
    VertexHandle v = impl_->dt.insert(Point(p.x, p.y));  // an existing location returns its vertex
    v->info().ids.push_back(id);
    impl_->vertex_of[id] = v;
    if (impl_->heap_valid && impl_->dt.number_of_vertices() != before) impl_->push_around(v);
}

bool DiscTriangulation::remove(uint32_t id) {
    auto it = impl_->vertex_of.find(id);
    if (it == impl_->vertex_of.end()) return false;
    VertexHandle v = it->second;
    auto& ids = v->info().ids;
    ids.erase(std::find(ids.begin(), ids.end(), id));
    if (ids.empty()) {
        impl_->dt.remove(v);
        impl_->heap_valid = false;
    }
    impl_->vertex_of.erase(it);
    return true;
}

bool DiscTriangulation::contains(uint32_t id) const { return impl_->vertex_of.count(id) != 0; }

DiscVec DiscTriangulation::point(uint32_t id) const {
    auto it = impl_->vertex_of.find(id);
    if (it == impl_->vertex_of.end()) throw std::out_of_range("no disc point " + std::to_string(id));
    return vec(it->second->point());
}

size_t DiscTriangulation::size() const { return impl_->vertex_of.size(); }

std::vector<uint32_t> DiscTriangulation::ids() const {
    std::vector<uint32_t> out;
    out.reserve(impl_->vertex_of.size());
    for (const auto& [id, v] : impl_->vertex_of) out.push_back(id);
    return out;
}

std::optional<DiscTriangulation::Worst> DiscTriangulation::worst() const {
    const Impl& m = *impl_;
    std::optional<Worst> best;
    auto worse = [](const Worst& a, const Worst& b) {  // a is worse than b
        return std::tie(a.shortest, a.second) < std::tie(b.shortest, b.second) ||
               (a.shortest == b.shortest && a.second == b.second && a.id > b.id);
    };
    for (auto v = m.dt.finite_vertices_begin(); v != m.dt.finite_vertices_end(); ++v) {
        if (v->info().sentinel) continue;
        const auto& ids = v->info().ids;
        // The lengths of the edges to other locations, the two shortest; duplicates are at 0.
        double l1 = kInf, l2 = kInf;
        auto add = [&](double l) {
            if (l < l1) l2 = l1, l1 = l;
            else if (l < l2) l2 = l;
        };
        for (size_t k = 1; k < ids.size(); ++k) add(0.0);
        const DiscVec p = vec(v->point());
        Delaunay::Vertex_circulator vc = m.dt.incident_vertices(v), done = vc;
        if (vc != nullptr) do {
                if (m.real(vc)) add(distance(p, vec(vc->point())));
            } while (++vc != done);
        const Worst w{*std::max_element(ids.begin(), ids.end()), l1, l2};
        if (!best || worse(w, *best)) best = w;
    }
    return best;
}

DiscTriangulation::Spot DiscTriangulation::best_spot() const {
    Impl& m = *impl_;
    if (m.vertex_of.empty()) return {{0.0, 0.0}, kInf};
    if (!m.heap_valid) m.rebuild();
    // The candidate with the largest bound whose bound is its true distance to the nearest point
    // (found by CGAL, exact predicates) is the best spot: every other candidate's bound is no
    // larger and bounds its own distance. Stale candidates (a point came nearer) go.
    while (!m.heap.empty()) {
        const Impl::Candidate c = m.heap.top();
        const VertexHandle v = m.dt.nearest_vertex(Point(c.x.x, c.x.y));
        if (v != nullptr && m.real(v)) {
            const double d = distance(c.x, vec(v->point()));
            if (d >= c.bound - 1e-12 * (1.0 + c.bound)) return {c.x, d};
        }
        m.heap.pop();
    }
    // Unreachable in exact arithmetic (the maximum is always a candidate); after round-off, the
    // best of a fresh candidate set by true distances.
    m.rebuild();
    Spot best{{0.0, 0.0}, -1.0};
    for (; !m.heap.empty(); m.heap.pop()) {
        const DiscVec x = m.heap.top().x;
        const VertexHandle v = m.dt.nearest_vertex(Point(x.x, x.y));
        if (v == nullptr || !m.real(v)) continue;
        const double d = distance(x, vec(v->point()));
        if (d > best.radius) best = {x, d};
    }
    m.heap_valid = false;
    return best;
}

std::vector<DiscTriangulation::Edge> DiscTriangulation::delaunay_edges() const {
    const Impl& m = *impl_;
    std::vector<Edge> out;
    for (auto e = m.dt.finite_edges_begin(); e != m.dt.finite_edges_end(); ++e) {
        const VertexHandle a = e->first->vertex(Delaunay::cw(e->second));
        const VertexHandle b = e->first->vertex(Delaunay::ccw(e->second));
        if (!m.real(a) || !m.real(b)) continue;
        out.push_back({a->info().ids.front(), b->info().ids.front(), vec(a->point()), vec(b->point())});
    }
    return out;
}

std::vector<DiscTriangulation::Cell> DiscTriangulation::voronoi_cells() const {
    const Impl& m = *impl_;
    std::vector<Cell> out;
    out.reserve(m.vertex_of.size());
    std::map<const void*, std::pair<std::vector<DiscVec>, double>> by_vertex;  // one cell per location
    for (const auto& [id, v] : m.vertex_of) {
        auto it = by_vertex.find(&*v);
        if (it == by_vertex.end()) {
            std::vector<DiscVec> polygon = m.cell(v);
            const double area = disc_polygon_area(polygon) / double(v->info().ids.size());
            it = by_vertex.emplace(&*v, std::make_pair(std::move(polygon), area)).first;
        }
        out.push_back({id, it->second.second, it->second.first});
    }
    return out;
}

}  // namespace ml
