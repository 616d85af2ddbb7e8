#pragma once
// The stage graph. A method is a recipe of named stages; each declares the parameters it reads and
// the stages it consumes, and its cache key hashes exactly those. So a parameter change re-runs only
// the stages that read it (and their dependents); everything else is reused from the session cache
// (pipeline/stage_cache.h).
#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <source_location>
#include <string>
#include <type_traits>
#include <vector>

#include <nlohmann/json.hpp>

#include "pipeline/params.h"
#include "pipeline/stage_cache.h"

namespace ml {

// A stage's output with the key that identifies it (for the stages that consume it).
template <class T>
struct Staged {
    std::shared_ptr<const T> value;
    StageKey key = 0;
    const T& operator*() const { return *value; }
    const T* operator->() const { return value.get(); }
};

// What a running stage reads and reports: the parameters it declared (only those: Params::declared),
// counts for the stats, and its output's size for the cache.
struct StageLog {
    Params params;
    ordered_json counts = ordered_json::object();
    size_t bytes = 0;
};

// Who produces a stage's output: the source file of the code that names it. Keys hash it, so two
// producers that happen to share a stage name (and reads, and inputs) never share an entry.
using StageProducer = std::source_location;

// A stage may return its value, or a unique_ptr to it (for types that cannot move, like a BVH).
template <class T, class R>
std::shared_ptr<const T> into_shared(R&& result) {
    if constexpr (std::is_same_v<std::decay_t<R>, std::unique_ptr<T>>)
        return std::shared_ptr<const T>(std::move(result));
    else
        return std::make_shared<const T>(std::forward<R>(result));
}

// One render's walk through the stage graph; records per stage: ran / reused / skipped, ms, counts.
class Stages {
public:
    Stages(StageCache& cache, const Params& params, StageKey scene_key)
        : cache_(cache), params_(params), scene_key_(scene_key) {}

    // Runs `compute(log)` unless an output with the same key is cached. The key hashes the stage's
    // name, the values of `reads`, and the keys of `inputs`. `cacheable = false` always runs it.
    template <class T, class Compute>
    Staged<T> run(const std::string& name, const std::vector<std::string>& reads, const std::vector<StageKey>& inputs,
                  Compute&& compute, bool cacheable = true, StageProducer producer = StageProducer::current()) {
        const StageKey key = make_key(name, reads, inputs, producer);
        if (cacheable)
            if (auto hit = cache_.find(key, typeid(T))) {
                record(name, "reused", 0.0, {});
                return {std::static_pointer_cast<const T>(hit), key};
            }
        StageLog log{params_.declared(reads, name)};
        const auto start = std::chrono::steady_clock::now();
        std::shared_ptr<const T> value = into_shared<T>(compute(log));
        const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
        if (cacheable) cache_.insert(key, typeid(T), value, std::max(log.bytes, sizeof(T)));
        record(name, "ran", ms, std::move(log.counts));
        return {value, key};
    }

    // For stages that run in steps (progressive passes): look the final output up, store it at the end.
    // The stream computes such a stage from declared(name, reads) alone.
    template <class T>
    std::optional<Staged<T>> cached(const std::string& name, const std::vector<std::string>& reads,
                                    const std::vector<StageKey>& inputs, StageProducer producer = StageProducer::current()) {
        const StageKey key = make_key(name, reads, inputs, producer);
        if (auto hit = cache_.find(key, typeid(T))) {
            record(name, "reused", 0.0, {});
            return Staged<T>{std::static_pointer_cast<const T>(hit), key};
        }
        return std::nullopt;
    }
    // A stored output, if any, without recording a stage: a lookup inside another stage's work (the
    // shadow-map stage looks up each map it would otherwise render).
    template <class T>
    std::shared_ptr<const T> find(const std::string& name, const std::vector<std::string>& reads,
                                  const std::vector<StageKey>& inputs, StageProducer producer = StageProducer::current()) {
        return std::static_pointer_cast<const T>(cache_.find(make_key(name, reads, inputs, producer), typeid(T)));
    }
    template <class T>
    Staged<T> store(const std::string& name, const std::vector<std::string>& reads, const std::vector<StageKey>& inputs,
                    std::shared_ptr<const T> value, size_t bytes, StageProducer producer = StageProducer::current()) {
        const StageKey key = make_key(name, reads, inputs, producer);
        cache_.insert(key, typeid(T), value, std::max(bytes, sizeof(T)));
        return {std::move(value), key};
    }

    // A stage the scene or the parameters make unnecessary, with the reason (shown in stats).
    void skip(const std::string& name, const std::string& reason);
    // Adds time and counts to a stage that runs in several steps (progressive passes).
    void record(const std::string& name, const std::string& status, double ms, ordered_json counts);

    // The parameters of a stage that runs in steps (cached / store), for the code that computes it.
    Params declared(const std::string& name, const std::vector<std::string>& reads) const {
        return params_.declared(reads, name);
    }

    // The byte budget the cache shares (a stage that keeps parts of its output apart sizes them by it).
    size_t cache_budget_bytes() const { return cache_.budget()->usage().max_bytes; }
    // The cache and scene this walk keys by, for another render of the same session (a preview's).
    StageCache& cache() const { return cache_; }
    StageKey scene_key() const { return scene_key_; }

    const ordered_json& stats() const { return stats_; }
    // Hashes the scene, the producer's source file, the stage's name, the values of `reads` and the
    // keys of `inputs`.
    StageKey make_key(const std::string& name, const std::vector<std::string>& reads,
                      const std::vector<StageKey>& inputs, const StageProducer& producer) const;

private:
    StageCache& cache_;
    const Params& params_;
    StageKey scene_key_;
    ordered_json stats_ = ordered_json::object();
};

uint64_t hash_string(const std::string& s);

}  // namespace ml
