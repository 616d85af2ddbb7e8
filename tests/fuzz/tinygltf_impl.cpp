// tinygltf's implementation, compiled into the fuzzer with its instrumentation, so that libFuzzer
// sees coverage inside the parser and the sanitizers check it. The renderer itself links Debian's
// libtinygltf.so, built from this very header (2.7.0); images are decoded by Debian's libstb.
#define TINYGLTF_IMPLEMENTATION
#include <tiny_gltf.h>
