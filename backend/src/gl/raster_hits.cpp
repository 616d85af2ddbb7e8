#include "gl/raster_hits.h"

#include <cstring>

#include "gl/device.h"
#include "gl/program.h"
#include "gl/scene_geometry.h"

namespace ml::gl {

RasterView RasterView::of(const PinholeCamera& camera) {
    RasterView v;
    v.eye = camera.eye();
    v.forward = camera.forward();
    v.up = camera.up() * camera.tan_half_fov_y();
    v.right = camera.right() * (camera.tan_half_fov_y() * float(camera.width()) / float(camera.height()));
    v.width = camera.width();
    v.height = camera.height();
    return v;
}

void set_view_uniforms(const Program& program, const RasterView& view, const std::string& prefix) {
    const auto set3 = [&](const char* name, vec3 v) { glUniform3f(program.uniform((prefix + name).c_str()), v.x, v.y, v.z); };
    set3("eye", view.eye);
    set3("right", view.right / glm::dot(view.right, view.right));
    set3("up", view.up / glm::dot(view.up, view.up));
    set3("forward", view.forward);
    glUniform1i(program.uniform((prefix + "orthographic").c_str()), view.orthographic);
    glUniform1f(program.uniform((prefix + "depth_range").c_str()), view.depth_range);
}

std::vector<Hit> raster_hits(const Scene& scene, uint64_t scene_key, const RasterView& view) {
    const int w = view.width, h = view.height;
    std::vector<uint32_t> texels = Device::get().run([&] {
        static Program& program = *new Program(Program::graphics("visibility.vert", "visibility.frag"));  // lives with the context
        const SceneGeometry& geometry = SceneGeometry::of(scene, scene_key);
        Texture ids = make_texture_2d(GL_RGBA32UI, w, h);
        Texture depth = make_texture_2d(GL_DEPTH_COMPONENT32F, w, h);
        Framebuffer fb = make_framebuffer(ids.id(), depth.id(), "the visibility buffer");

        // Reversed z (depth 1 at the near plane, 0 at infinity) with a float depth buffer: even
        // precision at every distance, so no near/far planes need choosing.
        glBindFramebuffer(GL_FRAMEBUFFER, fb.id());
        glViewport(0, 0, w, h);
        glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE);
        glEnable(GL_DEPTH_TEST);
        glDepthFunc(GL_GREATER);
        glDisable(GL_CULL_FACE);
        const GLuint none[4] = {0, 0, 0, 0};
        glClearBufferuiv(GL_COLOR, 0, none);
        const float far_depth = 0.0f;
        glClearBufferfv(GL_DEPTH, 0, &far_depth);

        program.use();
        set_view_uniforms(program, view);
        glUniform1f(program.uniform("near_plane"), 1e-4f * std::max(scene.bounds.diagonal(), 1e-30f));
        geometry.draw();

        std::vector<uint32_t> out(size_t(w) * h * 4);
        glGetTextureImage(ids.id(), 0, GL_RGBA_INTEGER, GL_UNSIGNED_INT, GLsizei(out.size() * 4), out.data());
        glBindFramebuffer(GL_FRAMEBUFFER, 0);
        check("rasterising the camera's visibility buffer");
        return out;
    });

    std::vector<Hit> hits(size_t(w) * h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const uint32_t* t = &texels[(size_t(h - 1 - y) * w + x) * 4];  // GL's row 0 is at the bottom
            if (t[0] == 0) continue;
            Hit& hit = hits[size_t(y) * w + x];
            hit.triangle = t[0] - 1;
            std::memcpy(&hit.u, &t[1], 4);
            std::memcpy(&hit.v, &t[2], 4);
        }
    return hits;
}

}  // namespace ml::gl
