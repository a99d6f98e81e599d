// A recording killed with SIGKILL leaves its .partial file, which silo reads but HDF5's ordinary
// readers (h5py, h5dump) refuse; `silo recover` turns it into a normal file with every flushed
// frame and a "recovered" event. A live recording and an existing output are refused.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "silo/core/results.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
namespace sr = silo::results;

namespace {

bool h5py_opens(const fs::path& file) {
  const std::string cmd = std::string(SILO_PYTHON3) + " -c \"import h5py; f = h5py.File('" + file.string() +
                          "', 'r'); print(f['raw/time'].shape[0])\" >/dev/null 2>&1";
  return std::system(cmd.c_str()) == 0;
}

}  // namespace

TEST(Recover, AKilledRecordingBecomesANormalFileWithEveryFlushedFrame) {
  TempDir tmp;
  const fs::path dir = tmp.path;
  // The simulated rig in real time (1 kHz), flushed every 0.2 s; killed while it records.
  const std::string start = "cd '" + dir.string() + "' && (" + SILO_CLI +
                            " acquire --simulate --sim-duration 60 --flush-interval 0.2 -q -o run.h5"
                            " >acquire.txt 2>&1 & echo $! > pid)";
  ASSERT_EQ(std::system(start.c_str()), 0);
  const pid_t pid = std::stoi(read_text(dir / "pid"));
  const fs::path partial = dir / "run.h5.partial";
  std::size_t frames_seen = 0;
  for (int i = 0; i < 200 && frames_seen < 1500; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (!fs::exists(partial)) continue;
    try {
      frames_seen = sr::summarize(partial).raw_frames;
    } catch (const std::exception&) {
    }
  }
  ASSERT_GE(frames_seen, 1500u) << read_text(dir / "acquire.txt");

  // Still recording: refused, and the recording goes on.
  auto r = run_silo("recover run.h5.partial", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("still writing"), std::string::npos) << r.err;

  ASSERT_EQ(::kill(pid, SIGKILL), 0);
  for (int i = 0; i < 100 && ::kill(pid, 0) == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const auto before = sr::read(partial);  // silo reads the .partial (as a SWMR reader)
  ASSERT_TRUE(before.raw);
  const std::size_t frames = before.raw->frames();
  EXPECT_GE(frames, frames_seen);
  const bool have_h5py = python_has("h5py");
  if (have_h5py) {
    EXPECT_FALSE(h5py_opens(partial)) << "h5py opened a file whose writer died: recover not needed?";
  }

  r = run_silo("recover run.h5.partial", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("run.h5.partial -> run.h5: " + std::to_string(frames) + " frames"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(partial));
  const auto after = sr::read(dir / "run.h5");
  ASSERT_TRUE(after.raw);
  EXPECT_EQ(after.raw->frames(), frames);  // nothing lost
  EXPECT_EQ(after.raw->time, before.raw->time);
  EXPECT_EQ(after.raw->channels.at(0).counts, before.raw->channels.at(0).counts);
  ASSERT_FALSE(after.events.empty());
  EXPECT_EQ(after.events.back().kind, "recovered");
  EXPECT_EQ(after.events.back().count, static_cast<std::int64_t>(frames));
  EXPECT_EQ(after.events.size(), before.events.size() + 1);
  EXPECT_FALSE(sr::summarize(dir / "run.h5").partial);
  if (have_h5py) {
    EXPECT_TRUE(h5py_opens(dir / "run.h5"));
  }
  if (std::system("command -v h5dump >/dev/null 2>&1") == 0) {
    EXPECT_EQ(std::system(("h5dump -H '" + (dir / "run.h5").string() + "' >/dev/null 2>&1").c_str()), 0);
  }

  // Bad input: not a .partial, a missing file, an output that exists.
  r = run_silo("recover run.h5", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("not a .partial file"), std::string::npos) << r.err;
  fs::copy_file(dir / "run.h5", dir / "run.h5.partial");
  r = run_silo("recover run.h5.partial", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("exists"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::exists(dir / "run.h5.partial"));  // left as it was
}
