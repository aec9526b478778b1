#include "core/memory.hpp"

#include <cstdlib>  // defines __GLIBC__ on glibc systems
#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace binpick {

void keepFreedMemory() {
#if defined(__GLIBC__)
  // mallopt(3): M_MMAP_THRESHOLD at most 32 MiB on 64-bit systems; setting it also stops
  // glibc's own threshold adjustment.
  mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
  mallopt(M_TRIM_THRESHOLD, 1024 * 1024 * 1024);
#endif
}

}  // namespace binpick
