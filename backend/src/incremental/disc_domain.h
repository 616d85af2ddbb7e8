#pragma once
// The VPL points of Incremental Instant Radiosity in the unit (Nusselt) disc, in a Delaunay
// triangulation (Laine et al. 2007; slides "Spatial Data Structures", "Deleting VPLs", "Generating
// New VPLs", "Computing VPL Intensities"): the worst point (the one with the shortest Delaunay
// edges), the best new spot (the centre of the largest empty circle in the disc), and the Voronoi
// cells clipped to the disc (the VPL weights; they sum to the disc's area, pi).
//
// CGAL does the triangulation in disc_domain.cpp alone (it is slow to compile); this header names
// no CGAL type. Points carry ids; several ids may share one location (duplicates), points may lie
// on the rim, be collinear, or be fewer than three.
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "incremental/disc_clip.h"

namespace ml {

class DiscTriangulation {
public:
    DiscTriangulation();
    ~DiscTriangulation();
    DiscTriangulation(DiscTriangulation&&) noexcept;
    DiscTriangulation& operator=(DiscTriangulation&&) noexcept;
    DiscTriangulation(const DiscTriangulation&) = delete;
    DiscTriangulation& operator=(const DiscTriangulation&) = delete;

    // Adds point `id` at p; a point outside the disc (round-off) is moved onto the rim. An id that
    // is already present is moved. Non-finite points are refused (std::invalid_argument).
    void insert(uint32_t id, DiscVec p);
    // Removes point `id`; false if there is none.
    bool remove(uint32_t id);
    bool contains(uint32_t id) const;
    DiscVec point(uint32_t id) const;  // std::out_of_range for an unknown id
    size_t size() const;               // points, duplicates counted
    std::vector<uint32_t> ids() const; // increasing

    // The worst point: the shortest Delaunay edge to another point (0 for a duplicate), ties broken
    // by the second shortest, then towards the larger id. Infinite lengths when it is alone.
    struct Worst {
        uint32_t id = 0;
        double shortest = 0.0;
        double second = 0.0;
    };
    std::optional<Worst> worst() const;

    // The best new spot: the point of the disc farthest from every point (the centre of the largest
    // empty circle), and that distance. It is a Voronoi vertex inside the disc, a Voronoi edge's
    // crossing of the rim, or the rim point opposite a point's own direction. With no points: the
    // centre (the spot's axis), at infinite distance.
    struct Spot {
        DiscVec point;
        double radius = 0.0;
    };
    Spot best_spot() const;

    // Delaunay edges between distinct locations, as the ids of one point at each end (the first
    // inserted there) and their positions.
    struct Edge {
        uint32_t a = 0, b = 0;
        DiscVec pa, pb;
    };
    std::vector<Edge> delaunay_edges() const;

    // Per point, in increasing id: its Voronoi cell (a bounded convex polygon, counter-clockwise;
    // it may reach outside the disc) and `area`, the cell's intersection with the disc. Points at
    // one location share its cell and split its area equally, so the areas sum to pi.
    struct Cell {
        uint32_t id = 0;
        double area = 0.0;
        std::vector<DiscVec> polygon;
    };
    std::vector<Cell> voronoi_cells() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace ml
