// Writes the synthetic results files of the figure gallery (docs/gallery.md, docs/gallery/make.sh).
#include <cstdio>
#include <filesystem>
#include <string>

#include "plot_samples.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: plot_gallery_data DIR\n");
    return 2;
  }
  namespace fs = std::filesystem;
  const fs::path dir = argv[1];
  fs::create_directories(dir);
  using namespace plot_samples;
  auto w = [&](const std::string& name, const silo::results::Run& run) { silo::results::write(dir / name, run); };
  w("peas_D20.h5", hard_discharge(0.020, 400, 1));
  w("peas_D16.h5", hard_discharge(0.016, 400, 7));
  w("hydrogel_D28.h5", soft_discharge(0.028, 400, 2));
  w("filling.h5", filling(300));
  for (double mu : {0.03, 0.1, 0.3, 0.5, 0.9}) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "sweep_hard_mu%.2f.h5", mu);
    w(buf, sweep_run(5e8, mu, 200));
    std::snprintf(buf, sizeof buf, "sweep_soft_mu%.2f.h5", mu);
    w(buf, sweep_run(1.25e5, mu, 200));
  }
  w("fields_soft.h5", fields(true, 20, 100));
  w("fields_hard.h5", fields(false, 20, 100));
  const double dd[] = {3.04, 4.0, 5.0, 6.5}, kk[] = {0.62, 0.71, 0.76, 0.8};
  for (int i = 0; i < 4; ++i) {
    auto run = hydraulic(dd[i], kk[i] * 1e-3, 0.03e-3);
    run.tables = fields(true, 4, 20, {4.0, 3.0, 2.0, 1.5, 1.0}).tables;
    auto& t = run.tables["orifice"];
    // flow rate growing with D, stress depending on the orifice size (as in the paper's sweep)
    std::vector<double> q, s;
    for (std::size_t k = 0; k < t.rows(); ++k) {
      const double x = t.at("fill_height").values[k] / silo_diameter;
      q.push_back(1e-3 * std::pow(dd[i], 2.5) * (0.4 + 0.12 * x));
      s.push_back((0.35 + 0.1 * i) * (1 - std::exp(-x / 2.5)) + 0.05);
    }
    t.set("flow_rate", "kg/s", q);
    for (auto& v : t.find("pressure_gradient")->values) v *= 1 + 0.25 * i;  // larger orifices, steeper drop
    t.set("stress_zz_normalized", "1", s);
    char buf[64];
    std::snprintf(buf, sizeof buf, "soft_D%.2fd.h5", dd[i]);
    w(buf, run);
  }
  w("beverloo.h5", beverloo(12));
  std::printf("wrote the gallery files to %s\n", dir.c_str());
  return 0;
}
