#include "pipeline/session.h"

#include <new>

#include "core/rng.h"
#include "pipeline/memory_budget.h"
#include "pipeline/preview.h"
#include "scene/gltf_loader.h"

namespace ml {
namespace {

[[noreturn]] void throw_out_of_memory(const Method& method, const RenderJob& job) {
    throw OutOfMemory(method.name + " at " + std::to_string(job.width()) + " x " + std::to_string(job.height()) +
                      " ran out of memory: lower width or height (or the sample and VPL counts)");
}

}  // namespace

RenderStream::RenderStream(const Method& method, std::unique_ptr<RenderJob> job,
                           std::shared_ptr<std::atomic<bool>> cancel, std::unique_ptr<RenderJob> preview)
    : method_(method), cancel_(std::move(cancel)), job_(std::move(job)), preview_(std::move(preview)) {
    if (preview_) return;  // the full render starts once the preview is out
    try {
        frames_ = method.start(*job_);
    } catch (const std::bad_alloc&) {
        throw_out_of_memory(method_, *job_);
    }
}

std::optional<Frame> RenderStream::render_preview() {
    std::unique_ptr<RenderJob> preview = std::move(preview_);
    std::optional<Frame> last;
    try {
        if (method_.preview_vpls) {
            const long long all = preview->params.integer("vpls"), some = method_.preview_vpls(*preview);
            if (some < all) {
                json fewer = preview->params.values();
                fewer["vpls"] = some;
                preview = preview->with(method_.schema.validate(fewer));
            }
        }
        const auto frames = method_.start(*preview);
        while (auto frame = frames->next()) last = std::move(frame);
    } catch (const std::bad_alloc&) {
        throw_out_of_memory(method_, *preview);
    }
    if (!last) return std::nullopt;
    preview_stages_ = preview->stages.stats();
    Frame frame = upscaled_preview(*last, job_->width(), job_->height());
    frame.stats = frame_stats(frame, *preview);
    frame.stats["width"] = job_->width();
    frame.stats["height"] = job_->height();
    frame.stats["params"] = job_->params.values();
    frame.stats["preview"] = {{"width", last->width}, {"height", last->height},
                              {"divisor", preview_size(job_->width(), job_->height(), method_.preview_pixels)->divisor}};
    if (method_.preview_vpls) {  // how many of the full frame's VPLs it gathered
        frame.stats["preview"]["vpls"] = preview->params.integer("vpls");
        frame.stats["preview"]["full_vpls"] = job_->params.integer("vpls");
    }
    return frame;
}

std::optional<Frame> RenderStream::next() {
    job_->throw_if_cancelled();
    if (preview_) {
        if (auto frame = render_preview()) return frame;
    }
    std::optional<Frame> frame;
    try {
        if (!frames_) frames_ = method_.start(*job_);
        frame = frames_->next();
    } catch (const std::bad_alloc&) {
        throw_out_of_memory(method_, *job_);
    }
    if (!frame) return std::nullopt;
    frame->stats = frame_stats(*frame, *job_);
    if (!preview_stages_.is_null()) frame->stats["stages"] = stages_with_preview(frame->stats["stages"], preview_stages_);
    return frame;
}

ordered_json RenderStream::frame_stats(const Frame& frame, const RenderJob& job) {
    ordered_json stats;
    stats["method"] = method_.name;
    stats["scene"] = job.scene->name;
    stats["width"] = frame.width;
    stats["height"] = frame.height;
    stats["frame_index"] = index_++;
    stats["time_s"] = job_->elapsed_s();  // since the render (its preview included) started
    stats["nonfinite"] = frame.image ? count_nonfinite(*frame.image) : 0;
    for (auto& [key, value] : frame.stats.items()) stats[key] = value;
    stats["stages"] = job.stages.stats();
    stats["params"] = job.params.values();
    stats["features"] = to_json(job.scene->features);
    stats["warnings"] = job.scene->warnings;
    return stats;
}

Session::Session(const std::filesystem::path& scene_file)
    : Session(std::make_shared<const Scene>(load_gltf(scene_file))) {}

Session::Session(std::shared_ptr<const Scene> scene) : scene_(std::move(scene)) {
    scene_key_ = hash_combine(hash_string(scene_->source.string() + "#" + scene_->name),
                              scene_->mesh.triangle_count());
}

std::unique_ptr<RenderStream> Session::start(const Method& method, const json& params, bool progressive,
                                             bool interactive) {
    auto cancel = std::make_shared<std::atomic<bool>>(false);
    Params valid = method.schema.validate(params);
    check_memory_budget(valid, method.memory, available_memory_bytes());
    std::unique_ptr<RenderJob> preview;
    if (interactive && method.previews)
        if (const auto size = preview_size(valid.int32("width"), valid.int32("height"), method.preview_pixels))
            preview = std::make_unique<RenderJob>(scene_, method.schema.validate(preview_params(method.schema, valid, *size)),
                                                  cache_, scene_key_, false, cancel);
    auto job = std::make_unique<RenderJob>(scene_, std::move(valid), cache_, scene_key_, progressive || interactive,
                                           cancel);
    return std::make_unique<RenderStream>(method, std::move(job), std::move(cancel), std::move(preview));
}

Frame Session::render(const Method& method, const json& params) {
    auto stream = start(method, params, false);
    std::optional<Frame> last;
    while (auto frame = stream->next()) last = std::move(frame);
    if (!last) throw std::logic_error("method " + method.name + " produced no frame");
    return std::move(*last);
}

}  // namespace ml
