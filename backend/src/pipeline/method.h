#pragma once
// A method: its name, its parameter schema, and how it starts a render. A render is a stream of
// frames: progressive methods refine (pt, ir with VPL batches), sequences advance (iir), the rest
// yield one frame.
#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "core/cancel.h"
#include "pipeline/frame.h"
#include "pipeline/memory_budget.h"
#include "pipeline/params.h"
#include "pipeline/preview.h"
#include "pipeline/stages.h"
#include "scene/scene.h"

namespace ml {

// Raised when a render ran out of memory past the budget check (pipeline/memory_budget.h): the
// std::bad_alloc, with what was being rendered and what to lower.
class OutOfMemory : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// Everything one render needs; it lives as long as the render's frame stream.
struct RenderJob {
    RenderJob(std::shared_ptr<const Scene> scene_, Params params_, StageCache& cache, StageKey scene_key,
              bool progressive_, std::shared_ptr<const std::atomic<bool>> cancel_)
        : scene(std::move(scene_)),
          params(std::move(params_)),
          camera(params.camera("camera", scene->default_camera())),
          stages(cache, params, scene_key),
          progressive(progressive_),
          cancel(std::move(cancel_)) {}
    RenderJob(const RenderJob&) = delete;  // `stages` refers to `params`
    RenderJob& operator=(const RenderJob&) = delete;

    std::shared_ptr<const Scene> scene;
    Params params;
    Camera camera;       // the `camera` parameter, or the scene's
    Stages stages;
    bool progressive;    // emit intermediate frames (otherwise only the final one)
    std::shared_ptr<const std::atomic<bool>> cancel;
    std::chrono::steady_clock::time_point started = std::chrono::steady_clock::now();

    int width() const { return params.int32("width"); }
    int height() const { return params.int32("height"); }
    double elapsed_s() const {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    }
    void throw_if_cancelled() const {
        ml::throw_if_cancelled(cancel.get());
    }
    // The same render with other (validated) parameters, through the same cache and cancel flag.
    std::unique_ptr<RenderJob> with(Params other) const {
        return std::make_unique<RenderJob>(scene, std::move(other), stages.cache(), stages.scene_key(), progressive, cancel);
    }
};

class FrameStream {
public:
    virtual ~FrameStream() = default;
    // The next frame, or nothing when the render is complete. Stats common to every method
    // (method, size, time, stages, nonfinite) are added by the session.
    virtual std::optional<Frame> next() = 0;
};

// A method whose render is one frame (the GL methods, iir's frame k): next() gives render() once.
class SingleFrameStream : public FrameStream {
public:
    std::optional<Frame> next() final {
        if (done_) return std::nullopt;
        done_ = true;
        return render();
    }

protected:
    virtual Frame render() = 0;

private:
    bool done_ = false;
};

struct Method {
    std::string name;
    std::string summary;
    std::string visibility;  // rays | shadow maps | none | point depth maps
    Schema schema;
    std::vector<BufferSpec> buffers;  // what its frames hold (tests/python/test_buffers.py holds them to it)
    std::function<std::unique_ptr<FrameStream>(RenderJob&)> start;
    MemoryModel memory = {};  // how its memory grows, for the budget check before a render starts
    // Its only frame is costly (a GL gather, a light tree's cuts): an interactive stream shows a
    // reduced-resolution preview first (pipeline/preview.h). Progressive methods refine anyway.
    bool previews = false;
    // About how many pixels its preview has: fewer for a method whose pixels cost more (lightcuts'
    // cuts cost some 40 us a pixel, a GL gather's a fraction of that), so that either answers at once.
    long long preview_pixels = kPreviewPixels;
    // How many VPLs its preview gathers, given the preview's job (all: its `vpls`), for a method whose
    // cost grows with VPLs it has not met before (ir-gl: a map each). The preview then gathers the
    // first ones, as a render with that many `vpls` does: the same VPLs, and what it makes for them
    // (their maps) the full frame reuses.
    std::function<long long(RenderJob& preview)> preview_vpls;
};

}  // namespace ml
