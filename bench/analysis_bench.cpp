// The analysis chain on a 2-channel 1 kHz recording of 100 s and of 1 h, against the same steps
// in numpy/scipy in the same run: CPU times (best of 3), ratio, time per sample (linearity), and
// the agreement of the two Q curves.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "silo/analysis/discharge.hpp"

namespace {

void write_bin(const std::filesystem::path& p, const std::vector<double>& v) {
  std::ofstream f(p, std::ios::binary);
  f.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(double)));
}
std::vector<double> read_bin(const std::filesystem::path& p, std::size_t n) {
  std::vector<double> v(n);
  std::ifstream f(p, std::ios::binary);
  f.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(n * sizeof(double)));
  return v;
}

// CPU time of this process (user + system): the machine is shared, wall time is not meaningful.
double cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace

int main(int argc, char** argv) {
  const std::string python = argc > 1 ? argv[1] : SILO_PYTHON3;
  const std::string script = std::string(SILO_BENCH_DIR) + "/analysis_chain.py";
  const auto dir =
      std::filesystem::temp_directory_path() / ("silo-analysis-bench-" + std::to_string(std::random_device{}()));
  std::filesystem::create_directories(dir);
  std::printf("%-10s %10s %12s %12s %8s %14s %12s\n", "length", "samples", "silo cpu s", "scipy cpu s", "ratio",
              "silo ns/sample", "max |dQ|/Q");
  silo::calibration_record::MassHeight mh;
  mh.kind = "linear";
  mh.silo_diameter = 0.144;
  mh.particle_density = 1000;
  mh.packing_fraction = 0.6;
  for (double duration : {100.0, 3600.0}) {
    const auto n = static_cast<std::size_t>(duration * 1000);
    const double total = 0.9 * duration * 0.1 - 0.1;  // kg: discharging over 90 % of the recording
    std::vector<double> t(n), m(n), f(n);
    std::mt19937_64 rng(1);
    std::normal_distribution<double> noise(0, 1);
    for (std::size_t i = 0; i < n; ++i) {
      t[i] = static_cast<double>(i) * 1e-3;
      const double out = std::clamp(0.1 * (t[i] - 0.05 * duration), 0.0, total);
      m[i] = out + 1e-3 * noise(rng);
      f[i] = 0.5 * 9.81 * (total - out) + 0.02 * std::sin(2 * 3.14159265 * 50 * t[i]) + 0.01 * noise(rng);
    }
    silo::analysis::DischargeOptions o;
    o.mass_height = mh;
    o.unit_grain_mass = 2.2e-4;
    // best of 3 (the machine is shared)
    double best = 1e300;
    silo::analysis::DischargeResult r;
    for (int rep = 0; rep < 3; ++rep) {
      const double a = cpu_seconds();
      r = silo::analysis::analyze_discharge(t, m, f, o);
      best = std::min(best, cpu_seconds() - a);
    }
    write_bin(dir / "t.bin", t);
    write_bin(dir / "m.bin", m);
    write_bin(dir / "f.bin", f);
    const auto taps = silo::analysis::BartlettWindow::from_width(1.0, 1000).taps();
    double py = 1e300;
    for (int rep = 0; rep < 3; ++rep) {
      const std::string cmd =
          python + " " + script + " " + dir.string() + " " + std::to_string(taps) + " > " + (dir / "py.txt").string();
      if (std::system(cmd.c_str()) != 0) {
        std::fprintf(stderr, "analysis_bench: %s failed\n", cmd.c_str());
        return 1;
      }
      std::ifstream pf(dir / "py.txt");
      double v = 0;
      pf >> v;
      py = std::min(py, v);
    }
    const auto qs = read_bin(dir / "q_scipy.bin", n);
    const auto& q = r.table.at("flow_rate").values;
    double worst = 0;
    for (std::size_t i = 0; i < n; ++i) worst = std::max(worst, std::fabs(q[i] - qs[i]) / 0.1);
    std::printf("%-10s %10zu %12.4f %12.4f %8.1f %14.1f %12.2e\n", duration < 1000 ? "100 s" : "1 h", n, best, py,
                py / best, best / static_cast<double>(n) * 1e9, worst);
  }
  std::filesystem::remove_all(dir);
  return 0;
}
