// The pair kernel's batch loop for the baseline instruction set, and the choice of variant
// (hertz_mindlin.hpp). SILO_PAIR_KERNEL=baseline|avx2|avx512 forces one (benchmarks; an unknown or
// unsupported name keeps the automatic choice).
#include <cstdlib>
#include <cstring>

#include "hertz_mindlin.hpp"

namespace silo::simulation::detail {

void hertz_mindlin_batch_baseline(const KernelConstants& kc, double dt, PairBatch& b, std::size_t count) {
#include "pair_kernel_loop.inc"
}
void hertz_mindlin_wall_batch_baseline(const KernelConstants& kc, double dt, WallBatch& b, std::size_t count){
#include "wall_kernel_loop.inc"
}

std::vector<PairKernelVariant> pair_kernel_variants() {
  std::vector<PairKernelVariant> out{{"baseline", &hertz_mindlin_batch_baseline, &hertz_mindlin_wall_batch_baseline}};
#if defined(SILO_PAIR_KERNEL_X86)
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx2"))
    out.push_back({"avx2", &hertz_mindlin_batch_avx2, &hertz_mindlin_wall_batch_avx2});
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl"))
    out.push_back({"avx512", &hertz_mindlin_batch_avx512, &hertz_mindlin_wall_batch_avx512});
#endif
  return out;
}

namespace {
const PairKernelVariant& chosen() {
  static const PairKernelVariant v = [] {
    const auto all = pair_kernel_variants();
    if (const char* want = std::getenv("SILO_PAIR_KERNEL"))
      for (const auto& k : all)
        if (std::strcmp(k.name, want) == 0) return k;
    return all.back();
  }();
  return v;
}
}  // namespace

void hertz_mindlin_batch(const KernelConstants& kc, double dt, PairBatch& b, std::size_t count) {
  chosen().kernel(kc, dt, b, count);
}
void hertz_mindlin_wall_batch(const KernelConstants& kc, double dt, WallBatch& b, std::size_t count) {
  chosen().wall_kernel(kc, dt, b, count);
}
const char* pair_kernel_name() { return chosen().name; }

}  // namespace silo::simulation::detail
