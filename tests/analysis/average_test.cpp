// Averages on a grid of h and of t: exact means, standard deviations and standard errors of
// known curves, source and provenance, and the error paths; plus silo average end to end.
#include "silo/analysis/average.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "silo/core/error.hpp"
#include "silo/core/names.hpp"
#include "test_util.hpp"

namespace sa = silo::analysis;
namespace sn = silo::names;

namespace {

// h falls linearly from h0 to 0 over [start, start + 40 s]; Q constant q.
silo::results::Run curve(double q, double h0, double start, const std::string& id) {
  silo::results::Run run;
  run.metadata.run_id = id;
  run.metadata.extra.set("discharge_start", start, "s");
  std::vector<double> t, h, Q, F, fl;
  for (int i = 0; i <= 5000; ++i) {
    const double ti = 0.01 * i;
    const double tau = std::clamp(ti - start, 0.0, 40.0);
    t.push_back(ti);
    h.push_back(h0 * (1 - tau / 40));
    Q.push_back(q);
    F.push_back(10 * h.back());
    unsigned f = 0;
    if (ti < start) f |= silo::flag_before_start;
    if (ti > start + 40) f |= silo::flag_after_end;
    fl.push_back(f);
  }
  silo::results::Table d;
  d.set(sn::time, "s", t);
  d.set(sn::fill_height, "m", h);
  d.set(sn::flow_rate, "kg/s", Q);
  d.set(sn::basal_force, "N", F);
  d.set(sn::flags, "1", fl);
  run.discharge = d;
  return run;
}

}  // namespace

TEST(Average, OnFillHeightGrid) {
  const std::vector<silo::results::Run> runs{curve(0.10, 0.8, 2.0, "a"), curve(0.12, 0.8, 3.0, "b"),
                                             curve(0.11, 0.7, 4.0, "c")};
  const auto out = sa::average_runs(runs, {}, {.grid = sa::Grid::fill_height, .points = 200});
  EXPECT_EQ(out.metadata.source, silo::results::Source::average);
  EXPECT_EQ(out.metadata.derived_from, (std::vector<std::string>{"a", "b", "c"}));
  const auto& d = *out.discharge;
  EXPECT_EQ(d.rows(), 200u);
  EXPECT_NEAR(d.at(sn::fill_height).values.back(), 0.7, 1e-12);  // common range
  for (std::size_t g = 0; g < d.rows(); ++g) {
    EXPECT_NEAR(d.at(sn::flow_rate).values[g], 0.11, 1e-12);
    EXPECT_NEAR(d.at("flow_rate_std").values[g], 0.01, 1e-12);
    EXPECT_NEAR(d.at("flow_rate_sem").values[g], 0.01 / std::sqrt(3.0), 1e-12);
    EXPECT_NEAR(d.at(sn::basal_force).values[g], 10 * d.at(sn::fill_height).values[g], 1e-9);
  }
  // time counts from each run's start: at h = 0.7 the runs are 5 s, 5 s and 0 s into the discharge.
  EXPECT_NEAR(d.at(sn::time).values.back(), (5.0 + 5.0 + 0.0) / 3, 0.02);
  EXPECT_NEAR(d.at(sn::time).values.front(), 40.0, 0.02);  // h = 0 at the end of every run
}

// Each repeat has its own filling: the average's packing fraction and fill height are the runs'
// mean (of the runs that record them), with their scatter beside it, not the first run's.
TEST(Average, PackingFractionIsTheRunsMean) {
  std::vector<silo::results::Run> runs{curve(0.10, 0.8, 2.0, "a"), curve(0.12, 0.8, 3.0, "b"),
                                       curve(0.11, 0.7, 4.0, "c")};
  const double phi[] = {0.728, 0.731, 0.730}, h0[] = {0.60, 0.59, 0.61};
  for (int r = 0; r < 3; ++r) runs[r].metadata.packing_fraction = phi[r], runs[r].metadata.fill_height = h0[r];
  const auto out = sa::average_runs(runs, {}, {.grid = sa::Grid::fill_height, .points = 50});
  EXPECT_NEAR(out.metadata.packing_fraction, 0.729666666666667, 1e-12);
  EXPECT_NEAR(out.metadata.extra.get("packing_fraction_std").value_or(0), std::sqrt(2.33333333333e-6), 1e-9);
  EXPECT_NEAR(out.metadata.fill_height, 0.60, 1e-12);
  EXPECT_NEAR(out.metadata.extra.get("fill_height_std").value_or(0), 0.01, 1e-12);
  runs[1].metadata.packing_fraction = silo::not_given;  // the runs that record it
  const auto partial = sa::average_runs(runs, {}, {.grid = sa::Grid::fill_height, .points = 50});
  EXPECT_NEAR(partial.metadata.packing_fraction, 0.729, 1e-12);
  EXPECT_NEAR(partial.metadata.extra.get("packing_fraction_std").value_or(0), std::sqrt(2e-6), 1e-9);
}

TEST(Average, OnTimeGridSinceTheStart) {
  const std::vector<silo::results::Run> runs{curve(0.10, 0.8, 2.0, "a"), curve(0.12, 0.8, 3.0, "b")};
  const auto out = sa::average_runs(runs, {}, {.grid = sa::Grid::time, .points = 101});
  const auto& d = *out.discharge;
  const auto& t = d.at(sn::time).values;
  EXPECT_NEAR(t.front(), -2.0, 1e-12);
  EXPECT_NEAR(t.back(), 47.0, 1e-12);
  for (std::size_t g = 0; g < d.rows(); ++g)
    if (t[g] > 0 && t[g] < 40) {
      EXPECT_NEAR(d.at(sn::fill_height).values[g], 0.8 * (1 - t[g] / 40), 1e-9);
    }
}

TEST(Average, BadInput) {
  EXPECT_THROW(sa::average_runs({curve(0.1, 0.8, 2, "a")}, {}), silo::InputError);
  auto b = curve(0.1, 0.8, 2, "b");
  b.discharge->columns.erase(b.discharge->columns.begin() + 1);  // no fill_height
  EXPECT_THROW(sa::average_runs({curve(0.1, 0.8, 2, "a"), b}, {}), silo::InputError);
  auto c = curve(0.1, 0.8, 2, "c");
  c.discharge.reset();
  EXPECT_THROW(sa::average_runs({curve(0.1, 0.8, 2, "a"), c}, {}), silo::InputError);
}

TEST(AverageCli, WritesAnAverageFile) {
  TempDir dir;
  silo::results::write(dir.path / "a.h5", curve(0.10, 0.8, 2.0, "a"));
  silo::results::write(dir.path / "b.h5", curve(0.12, 0.8, 3.0, "b"));
  int rc = -1;
  const auto log = run_command(std::string(SILO_CLI) + " average " + (dir.path / "a.h5").string() + " " +
                                   (dir.path / "b.h5").string() + " -o " + (dir.path / "avg.h5").string() +
                                   " --grid h --points 50 2>&1",
                               &rc);
  ASSERT_EQ(rc, 0) << log;
  const auto avg = silo::results::read(dir.path / "avg.h5");
  EXPECT_EQ(avg.metadata.source, silo::results::Source::average);
  EXPECT_EQ(avg.metadata.derived_from.size(), 2u);
  EXPECT_NEAR(avg.discharge->at(sn::flow_rate).values[10], 0.11, 1e-12);

  // A run of other grains: refused in one line, nothing written; --allow-mixed averages and warns.
  auto hard = curve(0.12, 0.8, 3.0, "hard");
  hard.metadata.material = "glass beads";
  auto soft = curve(0.10, 0.8, 2.0, "soft");
  soft.metadata.material = "hydrogel";
  silo::results::write(dir.path / "hard.h5", hard);
  silo::results::write(dir.path / "soft.h5", soft);
  const std::string both = " average " + (dir.path / "soft.h5").string() + " " + (dir.path / "hard.h5").string() +
                           " -o " + (dir.path / "mixed.h5").string();
  const auto refused = run_command(std::string(SILO_CLI) + both + " 2>&1", &rc);
  EXPECT_EQ(rc, 1) << refused;
  EXPECT_NE(refused.find("material: 'hydrogel' against 'glass beads'"), std::string::npos) << refused;
  EXPECT_EQ(std::count(refused.begin(), refused.end(), '\n'), 1) << refused;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "mixed.h5"));
  const auto allowed = run_command(std::string(SILO_CLI) + both + " --allow-mixed 2>&1", &rc);
  EXPECT_EQ(rc, 0) << allowed;
  EXPECT_NE(allowed.find("warning: metadata of"), std::string::npos) << allowed;
}

TEST(Average, RunsOfDifferentMaterialGrainsOrSiloAreRefusedUnlessAllowed) {
  auto soft = curve(0.10, 0.8, 2.0, "soft");
  soft.metadata.material = "hydrogel";
  soft.metadata.youngs_modulus = 1.25e5;
  soft.metadata.silo_diameter = 0.144;
  auto soft2 = curve(0.11, 0.8, 2.5, "soft2");
  soft2.metadata = soft.metadata;
  soft2.metadata.run_id = "soft2";
  soft2.metadata.silo_diameter = 0.1441;  // typed with one more digit: the same silo
  soft2.metadata.extra.set("discharge_start", 2.5, "s");
  EXPECT_NO_THROW(sa::average_runs({soft, soft2}, {"s1.h5", "s2.h5"}));

  auto hard = curve(0.12, 0.8, 3.0, "hard");
  hard.metadata.material = "glass beads";
  try {
    sa::average_runs({soft, soft2, hard}, {"s1.h5", "s2.h5", "h.h5"});
    FAIL() << "a soft and a hard run averaged";
  } catch (const silo::InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("material: 'hydrogel' against 'glass beads' (s1.h5 against h.h5)"), std::string::npos) << msg;
    EXPECT_NE(msg.find("--allow-mixed"), std::string::npos) << msg;
  }
  auto wide = soft2;
  wide.metadata.silo_diameter = 0.2;
  EXPECT_EQ(sa::metadata_differences(soft.metadata, wide.metadata),
            (std::vector<std::string>{"silo_diameter: 0.144 against 0.2"}));
  auto stiff = soft2;
  stiff.metadata.youngs_modulus = 5e8;
  EXPECT_EQ(sa::metadata_differences(soft.metadata, stiff.metadata).size(), 1u);

  sa::AverageOptions allow;
  allow.allow_mixed = true;
  const auto mixed = sa::average_runs({soft, hard}, {"s1.h5", "h.h5"}, allow);
  const auto note = mixed.metadata.extra.get_text("average_mixed");
  ASSERT_TRUE(note.has_value());
  EXPECT_NE(note->find("material: 'hydrogel' against 'glass beads' (h.h5)"), std::string::npos) << *note;
}
