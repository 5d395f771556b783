// Work sharing with stealing for the loops whose threads run unevenly: the contact passes, the
// per-particle sums with the kick, and the drift.
//
// Indices [0, n) are cut into chunks and the chunks into one contiguous range per thread, evenly
// by count: within a chunk of where OpenMP's static schedule cuts a loop, so that each thread
// works mostly on the particles whose data it wrote (reorder.hpp). A thread that has finished its
// own range takes chunks from the end of another's. On the 2-core machines of docs/performance.md one core often runs 30-60 % slower than
// the other for seconds at a time (the host's other load); a static split then waits for it at
// every loop's end. Which thread runs a chunk varies from run to run, so a caller keeps its
// results per index, or per chunk and adds them in chunk order: the same for any thread count and
// any stealing.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace tumbler {

// Particles per chunk of the per-particle loops (the drift, the sums and the kick).
inline constexpr std::size_t kParticleChunk = 64;

class ChunkQueue {
 public:
  ChunkQueue(std::size_t n, std::size_t chunk, int threads)
      : n_(n), chunk_(std::max<std::size_t>(chunk, 1)), slots_(static_cast<std::size_t>(std::max(threads, 1))) {
    const std::size_t nt = slots_.size();
    for (std::size_t t = 0; t < nt; ++t) {
      const std::uint64_t front = even_front(n_, chunk_, static_cast<int>(nt), static_cast<int>(t)),
                          back = even_front(n_, chunk_, static_cast<int>(nt), static_cast<int>(t) + 1);
      slots_[t].range.store(front | back << 32, std::memory_order_relaxed);
    }
  }
  // Thread t's range starts at chunk fronts[t] (ascending from fronts[0] = 0; threads =
  // fronts.size()) and ends where the next one's starts, the last one's at the end.
  ChunkQueue(std::size_t n, std::size_t chunk, const std::vector<std::size_t>& fronts)
      : n_(n), chunk_(std::max<std::size_t>(chunk, 1)), slots_(std::max<std::size_t>(fronts.size(), 1)) {
    const std::size_t nt = slots_.size();
    for (std::size_t t = 0; t < nt; ++t) {
      const std::uint64_t front = t < fronts.size() ? std::min(fronts[t], chunks()) : 0;
      const std::uint64_t back = t + 1 < nt ? std::min(fronts[t + 1], chunks()) : chunks();
      slots_[t].range.store(front | std::max(front, back) << 32, std::memory_order_relaxed);
    }
  }
  // The first chunk of thread t's range in the first constructor's even split.
  static std::size_t even_front(std::size_t n, std::size_t chunk, int threads, int t) {
    const std::size_t chunks = (n + chunk - 1) / chunk;
    return chunks * static_cast<std::size_t>(t) / static_cast<std::size_t>(threads);
  }
  std::size_t chunks() const { return (n_ + chunk_ - 1) / chunk_; }
  std::size_t chunk_size() const { return chunk_; }

  // The next chunk for thread t (0 <= t < threads): its own front first, then the back of the
  // others' ranges, in the order t + 1, t + 2, ... False when none is left.
  bool next(int t, std::size_t& chunk) {
    const std::size_t nt = slots_.size();
    if (take(slots_[static_cast<std::size_t>(t) % nt], true, chunk)) return true;
    for (std::size_t k = 1; k < nt; ++k)
      if (take(slots_[(static_cast<std::size_t>(t) + k) % nt], false, chunk)) return true;
    return false;
  }
  std::size_t begin(std::size_t chunk) const { return chunk * chunk_; }
  std::size_t end(std::size_t chunk) const { return std::min(n_, (chunk + 1) * chunk_); }

 private:
  // A range of chunks [front, back), the front in the low 32 bits: the owner takes from the front,
  // thieves from the back, both by compare-and-swap, so each chunk is taken once.
  struct alignas(64) Slot {
    std::atomic<std::uint64_t> range{0};
  };
  static bool take(Slot& s, bool front, std::size_t& chunk) {
    std::uint64_t r = s.range.load(std::memory_order_relaxed);
    for (;;) {
      const std::uint64_t f = r & 0xffffffffu, b = r >> 32;
      if (f >= b) return false;
      const std::uint64_t taken = front ? ((f + 1) | b << 32) : (f | (b - 1) << 32);
      if (s.range.compare_exchange_weak(r, taken, std::memory_order_relaxed)) {
        chunk = static_cast<std::size_t>(front ? f : b - 1);
        return true;
      }
    }
  }
  std::size_t n_, chunk_;
  std::vector<Slot> slots_;
};

}  // namespace tumbler
