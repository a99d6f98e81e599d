// The pieces of the browser view without a browser: Q(t) as the recording grows against the
// analysis of the whole run, the recorder's feed, the HTTP endpoints, and the CLI's refusals.
#include <gtest/gtest.h>
#include <httplib.h>

#include <atomic>
#include <cmath>
#include <random>
#include <thread>

#include "detail/flow_rate.hpp"
#include "live_util.hpp"
#include "silo/acquisition/live_feed.hpp"
#include "silo/analysis/discharge.hpp"
#include "silo/analysis/smoothing.hpp"
#include "silo/core/error.hpp"
#include "silo/core/results.hpp"
#include "silo/live/server.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
namespace sa = silo::acquisition;
namespace sl = silo::live;
namespace sr = silo::results;
using namespace live_test;

namespace {

// A discharge at 1 kHz: flat, then a ramp with a changing slope, with noise and jittered times.
void synthetic_run(std::size_t n, std::vector<double>& t, std::vector<double>& m) {
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, 2e-4), jitter(0, 2e-5);
  for (std::size_t i = 0; i < n; ++i) {
    const double ti = static_cast<double>(i) * 1e-3 + jitter(rng);
    t.push_back(ti);
    const double flow = ti < 2 ? 0 : 0.25 * (ti - 2) - 0.01 * (ti - 2) * (ti - 2);
    m.push_back(flow + noise(rng));
  }
}

}  // namespace

TEST(LiveFlowRate, SettledSamplesEqualTheWholeRunAnalysis) {
  std::vector<double> t, m;
  synthetic_run(9000, t, m);
  // The analysis' chain on the whole run (silo/analysis/discharge.cpp).
  const auto w = silo::analysis::BartlettWindow::from_width(1.0, 1000);
  const auto q_full =
      silo::analysis::smooth(silo::analysis::derivative(silo::analysis::smooth(t, w), silo::analysis::smooth(m, w)), w);
  silo::live::detail::LiveFlowRate live(1.0, 1000, 10);
  std::vector<double> qt, q;
  std::mt19937 rng(3);
  std::uniform_int_distribution<std::size_t> chunk(1, 700);
  std::size_t i = 0, emitted_before_end = 0;
  while (i < t.size()) {
    const std::size_t k = std::min(chunk(rng), t.size() - i);
    live.add({t.data() + i, k}, {m.data() + i, k}, qt, q);
    i += k;
    // Nothing is emitted that a later frame could still change.
    ASSERT_LE(qt.empty() ? 0 : static_cast<std::size_t>(std::llround(qt.back() * 1000)) + live.margin(), i + 1);
  }
  emitted_before_end = q.size();
  live.finish(qt, q);
  ASSERT_EQ(q.size(), (t.size() + 9) / 10);  // every 10th sample, each exactly once
  EXPECT_GT(emitted_before_end, q.size() - 200);
  double worst = 0;
  for (std::size_t k = 0; k < q.size(); ++k) {
    ASSERT_EQ(qt[k], t[10 * k]);
    worst = std::max(worst, std::abs(q[k] - q_full[10 * k]));
  }
  EXPECT_LT(worst, 1e-9) << "the live Q differs from the whole-run analysis";
  // And it is a flow rate: about 0.25 - 0.02 (t - 2) kg/s in the middle of the ramp.
  EXPECT_NEAR(q[500], 0.25 - 0.02 * 3, 5e-3);
}

TEST(LiveFeed, HandsOverEveryFrameInOrderWhileTheDisplayReads) {
  sa::LiveFeed feed(1 << 22);
  constexpr std::size_t n = 200000;
  std::atomic<bool> done{false};
  std::thread producer([&] {
    sa::LiveState st;
    std::vector<double> t, v;
    for (std::size_t i = 0; i < n;) {
      t.clear();
      v.clear();
      for (std::size_t k = 0; k < 37 && i < n; ++k, ++i) {
        t.push_back(static_cast<double>(i));
        v.push_back(static_cast<double>(i) * 2);
        v.push_back(-static_cast<double>(i));
      }
      st.frames_received = i;
      feed.publish(t, v, 2, st, i == n);
    }
    done = true;
  });
  sa::LiveBatch got;
  const auto until = std::chrono::steady_clock::now() + 20s;
  while (got.time.size() < n && std::chrono::steady_clock::now() < until) feed.take(got);
  producer.join();
  EXPECT_TRUE(done);
  ASSERT_EQ(got.time.size(), n);
  ASSERT_EQ(got.values.size(), 2 * n);
  for (std::size_t i = 0; i < n; ++i) {
    ASSERT_EQ(got.time[i], static_cast<double>(i));
    ASSERT_EQ(got.values[2 * i], 2.0 * static_cast<double>(i));
  }
  EXPECT_EQ(got.state.display_frames_dropped, 0u);
}

TEST(LiveFeed, ADisplayThatDoesNotReadLosesTheOldestDisplayFramesCounted) {
  sa::LiveFeed feed(1000);
  sa::LiveState st;
  for (int i = 0; i < 5000; ++i) {
    const double t = i, v = 10.0 * i;
    feed.publish({&t, 1}, {&v, 1}, 1, st);
  }
  sa::LiveBatch got;
  ASSERT_TRUE(feed.take(got));
  ASSERT_EQ(got.time.size(), 1000u);
  EXPECT_EQ(got.time.front(), 4000.0);
  EXPECT_EQ(got.time.back(), 4999.0);
  EXPECT_EQ(got.state.display_frames_dropped, 4000u);
  EXPECT_FALSE(feed.take(got));
}

TEST(LiveServe, ListenAddresses) {
  EXPECT_EQ(sl::parse_listen_address("8080").host, "127.0.0.1");
  EXPECT_EQ(sl::parse_listen_address("8080").port, 8080);
  EXPECT_EQ(sl::parse_listen_address("0.0.0.0:9000").host, "0.0.0.0");
  EXPECT_EQ(sl::parse_listen_address("[::1]:9000").host, "::1");
  EXPECT_EQ(sl::parse_listen_address("localhost:0").port, 0);
  for (const char* bad : {"", "http", "70000", "host:", ":80", "1:2:3", "[::1]", "12ab", "-1"}) {
    EXPECT_THROW(sl::parse_listen_address(bad), silo::ConfigError) << bad;
  }
  EXPECT_TRUE(sl::is_loopback("127.0.0.1"));
  EXPECT_TRUE(sl::is_loopback("::1"));
  EXPECT_FALSE(sl::is_loopback("0.0.0.0"));
  EXPECT_FALSE(sl::is_loopback("192.0.2.1"));
}

TEST(LiveServe, StreamsTheFeedAndIsReadOnly) {
  auto feed = std::make_shared<sa::LiveFeed>();
  sl::ServeOptions so;
  so.address.port = 0;
  auto server = sl::Server::for_recording(so, feed);
  ASSERT_GT(server->port(), 0);
  sa::LiveState st;
  st.phase = sa::RecordingPhase::recording;
  st.channel_names = {"basal_force", "discharged_mass"};
  st.channel_units = {"N", "kg"};
  st.nominal_rate_hz = 1000;
  std::vector<double> t, v;
  for (int i = 0; i < 3000; ++i) {
    t.push_back(i * 1e-3);
    v.push_back(10 - i * 1e-3);
    v.push_back(i < 1000 ? 0 : (i - 1000) * 2.5e-4);
  }
  st.frames_received = st.frames_written = 3000;
  feed->publish(t, v, 2, st);

  httplib::Client client("127.0.0.1", server->port());
  auto page = client.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_NE(page->body.find("<title>silo</title>"), std::string::npos);
  EXPECT_NE(page->body.find("EventSource(\"/api/stream\")"), std::string::npos);
  // The status reaches /api/status within a few update intervals.
  std::string status;
  for (int k = 0; k < 50 && status.find("\"frames_sent\":3000") == std::string::npos; ++k) {
    std::this_thread::sleep_for(20ms);
    status = client.Get("/api/status")->body;
  }
  EXPECT_NE(status.find("\"frames_sent\":3000"), std::string::npos) << status;
  EXPECT_NE(status.find("\"phase\":\"flowing\""), std::string::npos) << status;  // Q = 0.25 kg/s
  // The event stream replays from the start: the first message starts at frame 0.
  std::string events;
  client.set_read_timeout(2, 0);
  client.Get("/api/stream", [&](const char* data, std::size_t len) {
    events.append(data, len);
    return events.find("event: status") == std::string::npos;
  });
  EXPECT_EQ(events.rfind("id: 0\nevent: frames\ndata: {\"i\":0,\"t\":[0,0.001,", 0), 0u) << events.substr(0, 200);
  // Nothing changes anything.
  for (const char* path : {"/", "/api/stream", "/api/status"}) {
    auto r = client.Post(path, "x", "text/plain");
    ASSERT_TRUE(r);
    EXPECT_TRUE(r->status == 404 || r->status == 405) << path << " " << r->status;
  }
  // Before the trigger the page says armed.
  st.phase = sa::RecordingPhase::armed;
  feed->publish({}, {}, 2, st);
  for (int k = 0; k < 50 && status.find("\"phase\":\"armed\"") == std::string::npos; ++k) {
    std::this_thread::sleep_for(20ms);
    status = client.Get("/api/status")->body;
  }
  EXPECT_NE(status.find("\"phase\":\"armed\""), std::string::npos) << status;
  // A second server on the same port is refused with a message that says so.
  sl::ServeOptions same = so;
  same.address.port = server->port();
  try {
    sl::Server::for_recording(same, std::make_shared<sa::LiveFeed>());
    ADD_FAILURE() << "bound a port in use";
  } catch (const silo::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("in use"), std::string::npos) << e.what();
  }
  server->stop();
}

TEST(LiveServe, FilesServeEveryTableAndTheirCsv) {
  TempDir tmp;
  sr::Run run;
  run.metadata.source = sr::Source::simulation;
  sr::Table d;
  d.set("time", "s", {0, 0.5, 1, 1.5});
  d.set("flow_rate", "kg/s", {0, 0.2, 0.25, 0.24});
  run.discharge = d;
  sr::FitRecord fit;
  fit.name = "beverloo";
  fit.termination = silo::results::Termination::converged;
  fit.residuals.set("abscissa", "m", {0.02, 0.03});
  fit.residuals.set("data", "kg/s", {0.1, 0.3});
  fit.residuals.set("model", "kg/s", {0.11, 0.29});
  fit.residuals.set("residual", "kg/s", {-0.01, 0.01});
  run.fits.push_back(fit);
  const fs::path file = tmp.path / "sim.h5";
  sr::write(file, run);
  sl::ServeOptions so;
  so.address.port = 0;
  auto server = sl::Server::for_files(so, {file});
  httplib::Client client("127.0.0.1", server->port());
  auto r = client.Get("/api/file?i=0");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  EXPECT_NE(
      r->body.find("{\"name\":\"discharge\",\"columns\":[{\"name\":\"time\",\"unit\":\"s\",\"values\":[0,0.5,1,1.5]}"),
      std::string::npos)
      << r->body.substr(0, 300);
  EXPECT_NE(r->body.find("\"name\":\"fits/beverloo\""), std::string::npos);
  auto csv = client.Get("/api/export.csv?i=0&table=discharge");
  ASSERT_TRUE(csv);
  EXPECT_EQ(csv->body, "time [s],flow_rate [kg/s]\n0,0\n0.5,0.2\n1,0.25\n1.5,0.24\n");
  EXPECT_NE(csv->get_header_value("Content-Disposition").find("sim_discharge.csv"), std::string::npos);
  EXPECT_EQ(client.Get("/api/export.csv?i=0&table=nothing")->status, 404);
  EXPECT_EQ(client.Get("/api/file?i=7")->status, 404);
  server->stop();
  // A file that is not a results file is refused before anything is served.
  std::ofstream(tmp.path / "notes.h5") << "not hdf5";
  EXPECT_THROW(sl::Server::for_files(so, {tmp.path / "notes.h5"}), silo::FormatError);
}

TEST(LiveCli, BadOptionsAndATakenPortAreOneLineErrors) {
  if (!fs::exists(SILO_CLI)) GTEST_SKIP() << "build the silo target first";
  TempDir tmp;
  const auto out = (tmp.path / "x.h5").string();
  auto r =
      run_shell(std::string(SILO_CLI) + " acquire --simulate --sim-fast --serve-linger 0 --serve nonsense -o " + out);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_EQ(r.output, "silo: error: serve: 'nonsense' is not [HOST:]PORT with a port 0-65535\n");
  EXPECT_FALSE(fs::exists(out));
  // A port in use: refused before the recording starts, nothing written.
  httplib::Server squatter;
  const int port = squatter.bind_to_any_port("127.0.0.1");
  ASSERT_GT(port, 0);
  r = run_shell(std::string(SILO_CLI) + " acquire --simulate --sim-fast --serve-linger 0 --serve " +
                std::to_string(port) + " -o " + out);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("silo: error: serve: cannot listen on 127.0.0.1:" + std::to_string(port) + " (in use"),
            std::string::npos)
      << r.output;
  EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(out + ".partial"));
  // silo view of something that is not a results file, or of nothing.
  std::ofstream(tmp.path / "notes.txt") << "hello\n";
  r = run_shell(std::string(SILO_CLI) + " view " + (tmp.path / "notes.txt").string() + " --serve 0");
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_EQ(r.output.rfind("silo: error: ", 0), 0u) << r.output;
  EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
  r = run_shell(std::string(SILO_CLI) + " view");
  EXPECT_EQ(r.status, 2) << r.output;
  r = run_shell(std::string(SILO_CLI) + " view " + out + " --serve 1:2:3");
  EXPECT_EQ(r.status, 2) << r.output;  // the file does not exist: a bad command line
}
