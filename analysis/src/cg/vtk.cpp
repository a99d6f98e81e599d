#include "silo/analysis/cg/vtk.hpp"

#include <unistd.h>

#include <cmath>
#include <fstream>
#include <string>
#include <system_error>

#include "silo/core/error.hpp"

namespace silo::analysis::cg {

namespace {

namespace fs = std::filesystem;

fs::path temp_for(const fs::path& path) {
  std::string name = ".";
  name.append(path.filename().string());
  name.append(".tmp-");
  name.append(std::to_string(::getpid()));
  return path.parent_path() / name;
}

void finish(std::ofstream& out, const fs::path& tmp, const fs::path& path) {
  out.close();
  if (!out) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw FormatError("cannot write " + path.string());
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw FormatError("cannot write " + path.string() + ": " + ec.message());
  }
}

std::ofstream open(const fs::path& tmp, const fs::path& path) {
  std::ofstream out(tmp);
  if (!out) throw FormatError("cannot write " + path.string());
  out.precision(9);
  return out;
}

double finite(double v) { return std::isfinite(v) ? v : 0.0; }

}  // namespace

void write_vtk_particles(const fs::path& path, const results::Snapshot& s) {
  const std::size_t n = s.particles();
  if (s.position.size() != 3 * n) throw InputError("snapshot has no positions for its particles");
  const fs::path tmp = temp_for(path);
  std::ofstream out = open(tmp, path);
  out << "# vtk DataFile Version 3.0\nsilo snapshot t=" << s.time << " s\nASCII\nDATASET POLYDATA\n";
  out << "POINTS " << n << " double\n";
  for (std::size_t i = 0; i < n; ++i)
    out << s.position[3 * i] << ' ' << s.position[3 * i + 1] << ' ' << s.position[3 * i + 2] << '\n';
  out << "VERTICES " << n << ' ' << 2 * n << '\n';
  for (std::size_t i = 0; i < n; ++i) out << "1 " << i << '\n';
  out << "POINT_DATA " << n << '\n';
  out << "SCALARS radius double 1\nLOOKUP_TABLE default\n";
  for (std::size_t i = 0; i < n; ++i) out << s.radius[i] << '\n';
  if (s.mass.size() == n) {
    out << "SCALARS mass double 1\nLOOKUP_TABLE default\n";
    for (std::size_t i = 0; i < n; ++i) out << s.mass[i] << '\n';
  }
  if (s.velocity.size() == 3 * n) {
    out << "VECTORS velocity double\n";
    for (std::size_t i = 0; i < n; ++i)
      out << s.velocity[3 * i] << ' ' << s.velocity[3 * i + 1] << ' ' << s.velocity[3 * i + 2] << '\n';
  }
  finish(out, tmp, path);
}

void write_vtk_fields(const fs::path& path, const results::FieldSet& f, std::size_t frame) {
  if (frame >= f.frames()) throw ConfigError("field set '" + f.name + "' has no frame " + std::to_string(frame));
  std::vector<double> xs, ys, zs;
  if (f.geometry == "rz" && f.axes.size() == 2) {
    zs = f.axes[0].values;
    xs = f.axes[1].values;
    ys = {0.0};
  } else if (f.geometry == "xyz" && f.axes.size() == 3) {
    zs = f.axes[0].values;
    ys = f.axes[1].values;
    xs = f.axes[2].values;
  } else {
    throw InputError("field set '" + f.name + "' has an unknown geometry '" + f.geometry + "'");
  }
  const std::size_t np = xs.size() * ys.size() * zs.size();
  const fs::path tmp = temp_for(path);
  std::ofstream out = open(tmp, path);
  out << "# vtk DataFile Version 3.0\nsilo fields " << f.name << " (" << f.geometry << ") frame " << frame
      << " t=" << (frame < f.frame_time.size() ? f.frame_time[frame] : 0.0) << " s\nASCII\n"
      << "DATASET RECTILINEAR_GRID\nDIMENSIONS " << xs.size() << ' ' << ys.size() << ' ' << zs.size() << '\n';
  auto coords = [&](const char* name, const std::vector<double>& v) {
    out << name << ' ' << v.size() << " double\n";
    for (double x : v) out << x << ' ';
    out << '\n';
  };
  coords("X_COORDINATES", xs);
  coords("Y_COORDINATES", ys);
  coords("Z_COORDINATES", zs);
  out << "POINT_DATA " << np << '\n';
  for (const auto& field : f.fields) {
    if (field.data.size() != f.frames() * np) continue;
    out << "SCALARS " << field.name << " double 1\nLOOKUP_TABLE default\n";
    const double* d = field.data.data() + frame * np;
    for (std::size_t k = 0; k < np; ++k) out << finite(d[k]) << '\n';
  }
  finish(out, tmp, path);
}

}  // namespace silo::analysis::cg
