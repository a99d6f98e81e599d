// hertz_mindlin_batch() compiled for AVX512 (simulation/CMakeLists.txt sets the flags for this file
// only; pair_kernel.cpp calls it only when the CPU has it).
#include "hertz_mindlin.hpp"

namespace silo::simulation::detail {

void hertz_mindlin_batch_avx512(const KernelConstants& kc, double dt, PairBatch& b, std::size_t count) {
#include "pair_kernel_loop.inc"
}
void hertz_mindlin_wall_batch_avx512(const KernelConstants& kc, double dt, WallBatch& b, std::size_t count) {
#include "wall_kernel_loop.inc"
}

}  // namespace silo::simulation::detail
