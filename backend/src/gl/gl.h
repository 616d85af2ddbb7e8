#pragma once
// OpenGL 4.5 core entry points. They are linked from GLVND's libOpenGL, which dispatches every call
// to the vendor of the EGL context current on the calling thread (Mesa here, NVIDIA on a GPU), so
// no loader is needed. Only code that runs on the GL thread (gl/device.h) may call them.
#ifndef GL_GLEXT_PROTOTYPES
#define GL_GLEXT_PROTOTYPES 1
#endif
#include <GL/glcorearb.h>

#include <stdexcept>
#include <string>

namespace ml::gl {

// Raised when no OpenGL 4.5 context can be made (no EGL display, no driver): the GL methods fail
// with it, the CPU methods are unaffected.
class Unavailable : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// Raised by a GL error or a failed framebuffer, naming what was being done.
class Error : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// Throws Error if the GL has recorded an error since the last check.
void check(const char* what);

}  // namespace ml::gl
