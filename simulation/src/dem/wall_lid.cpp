// A lid: the plane z = z_lid facing down (closed boxes in tests).
#include "walls.hpp"

namespace silo::simulation::detail {
namespace {

class Lid final : public WallType {
 public:
  explicit Lid(double z) : z_(z) {}
  WallReach reach() const override {
    WallReach r;
    r.z_lo = z_;
    return r;
  }
  bool contact(const double p[3], double r, WallHit& hit) const override {
    hit.delta = r - (z_ - p[2]);
    if (hit.delta <= 0) return false;
    hit.normal[0] = 0;
    hit.normal[1] = 0;
    hit.normal[2] = -1;
    hit.point[0] = p[0];
    hit.point[1] = p[1];
    hit.point[2] = z_;
    hit.part = lid;
    return true;
  }

 private:
  double z_;
};

}  // namespace

std::unique_ptr<WallType> make_lid(double z_lid) { return std::make_unique<Lid>(z_lid); }

}  // namespace silo::simulation::detail
