// The silo's side wall: the cylinder x^2 + y^2 = R^2, touched from inside.
#include <cmath>

#include "walls.hpp"

namespace silo::simulation::detail {
namespace {

class SideCylinder final : public WallType {
 public:
  explicit SideCylinder(double radius) : radius_(radius) {}
  WallReach reach() const override {
    WallReach r;
    r.rho_lo = radius_;
    return r;
  }
  bool contact(const double p[3], double r, WallHit& hit) const override {
    const double rho = std::sqrt(p[0] * p[0] + p[1] * p[1]);
    hit.delta = rho + r - radius_;
    if (hit.delta <= 0 || rho == 0) return false;
    hit.normal[0] = -p[0] / rho;
    hit.normal[1] = -p[1] / rho;
    hit.normal[2] = 0;
    hit.point[0] = p[0] / rho * radius_;
    hit.point[1] = p[1] / rho * radius_;
    hit.point[2] = p[2];
    hit.part = side_wall;
    return true;
  }

 private:
  double radius_;
};

}  // namespace

std::unique_ptr<WallType> make_side_cylinder(double radius) { return std::make_unique<SideCylinder>(radius); }

}  // namespace silo::simulation::detail
