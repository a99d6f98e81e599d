#pragma once
// RAII over FFTW's aligned buffers and plans, for the smoothing and the spectra.
#include <fftw3.h>

#include <memory>
#include <type_traits>

namespace silo::analysis::detail {

struct FftwFree {
  void operator()(void* p) const { fftw_free(p); }
};
struct PlanDestroy {
  void operator()(fftw_plan p) const { fftw_destroy_plan(p); }
};
using Plan = std::unique_ptr<std::remove_pointer_t<fftw_plan>, PlanDestroy>;

}  // namespace silo::analysis::detail
