// How far apart the machine's first two CPUs are: the round trip of one cache line between two
// threads pinned to CPUs 0 and 1 (one atomic, each thread waiting for the other's write). On the
// project's 2-vCPU machines it is 100-170 ns while the host is quiet and 400-470 ns in its busy
// stretches, and a 2-thread step then takes about a third longer with the same work
// (docs/performance.md, session 13), so bench-sim reports it beside its timings.
#pragma once

#include <pthread.h>
#include <sched.h>

#include <atomic>
#include <chrono>
#include <thread>

namespace tumbler::bench {

// Mean round trip in ns over `trips`, or a negative value where there are not two CPUs to pin
// to. Gives up after about a second (a CPU taken by something else): the value then says so.
inline double core_round_trip_ns(int trips = 100000) {
  if (std::thread::hardware_concurrency() < 2) return -1.0;
  std::atomic<int> turn{0};
  std::atomic<bool> pinned_ok{true}, give_up{false};
  auto pin = [&](int cpu) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(cpu, &set);
    if (pthread_setaffinity_np(pthread_self(), sizeof set, &set) != 0) pinned_ok = false;
  };
  const auto limit = std::chrono::steady_clock::now() + std::chrono::seconds(1);
  std::thread echo([&] {
    pin(1);
    for (int k = 0; k < trips && !give_up.load(std::memory_order_relaxed); ++k) {
      while (turn.load(std::memory_order_acquire) != 2 * k + 1)
        if (give_up.load(std::memory_order_relaxed)) return;
      turn.store(2 * k + 2, std::memory_order_release);
    }
  });
  double ns = -1.0;
  std::thread ping([&] {
    pin(0);
    const auto t0 = std::chrono::steady_clock::now();
    int k = 0;
    for (; k < trips; ++k) {
      turn.store(2 * k + 1, std::memory_order_release);
      // (the clock read only every 4096 spins: it would add its own time to the round trips)
      for (unsigned spins = 1; turn.load(std::memory_order_acquire) != 2 * k + 2; ++spins)
        if (spins % 4096 == 0 && std::chrono::steady_clock::now() > limit) {
          give_up = true;
          break;
        }
      if (give_up) break;
    }
    const double elapsed = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count();
    ns = k > 0 ? elapsed / k : -1.0;
  });
  ping.join();
  give_up = true;
  echo.join();
  return pinned_ok ? ns : -1.0;
}

}  // namespace tumbler::bench
