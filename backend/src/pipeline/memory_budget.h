#pragma once
// A render whose per-pixel buffers cannot fit in the memory this machine has free is refused before
// anything is allocated, with an error naming the fields to lower. Allocating would end in
// std::bad_alloc at best, and at worst in the kernel's OOM killer, which takes the server with it.
#include <cstddef>

#include "pipeline/params.h"

namespace ml {

// What a render of `params` needs at least, in bytes: per pixel its sums and image; per receiver
// (gather_spp a pixel, for the methods that have it) the G-buffer entry and its sums.
size_t render_bytes_estimate(const Params& params);

// The memory available to new allocations (Linux: MemAvailable), or 0 where it cannot be read.
size_t available_memory_bytes();

// Throws ParamError (on gather_spp where a pixel has several receivers, else on width) when the estimate
// exceeds `available` bytes; 0 = unknown: nothing is refused.
void check_memory_budget(const Params& params, size_t available);

}  // namespace ml
