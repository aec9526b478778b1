#include "core/memory.hpp"

#include <cstdlib>  // defines __GLIBC__ on glibc systems
#include <fstream>
#if defined(__GLIBC__)
#include <malloc.h>
#endif
#include <unistd.h>

namespace binpick {

void keepFreedMemory() {
#if defined(__GLIBC__)
  // mallopt(3): M_MMAP_THRESHOLD at most 32 MiB on 64-bit systems; setting it also stops
  // glibc's own threshold adjustment.
  mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
  mallopt(M_TRIM_THRESHOLD, 1024 * 1024 * 1024);
#endif
}

MemoryUse memoryUse() {
  MemoryUse m;
  // statm: size resident shared text lib data dt, in pages
  std::ifstream statm("/proc/self/statm");
  std::size_t size = 0, resident = 0;
  const long page = sysconf(_SC_PAGESIZE);
  if (statm >> size >> resident && page > 0)
    m.rss_kb = resident * static_cast<std::size_t>(page) / 1024;
#if defined(__GLIBC__) && (__GLIBC__ > 2 || (__GLIBC__ == 2 && __GLIBC_MINOR__ >= 33))
  const struct mallinfo2 mi = mallinfo2();
  m.heap_in_use_kb = (mi.uordblks + mi.hblkhd) / 1024;
  m.heap_held_kb = (mi.arena + mi.hblkhd) / 1024;
#endif
  return m;
}

}  // namespace binpick
