// The acquisition writer: SWMR, chunked extendible datasets, flushed on demand (at least once a
// second by the caller). Every object exists before SWMR writing starts, as SWMR requires.
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "detail/layout.hpp"
#include "silo/core/version.hpp"

namespace silo::results {

namespace fs = std::filesystem;
using namespace detail;

namespace {

// One growing 1-D dataset.
struct Growing {
  Handle dataset;
  hid_t mem_type = H5I_INVALID_HID;
  std::size_t element_size = 0;
  hsize_t size = 0;

  void append(const void* data, hsize_t n, const Where& w, const char* what) {
    if (n == 0) return;
    QuietErrors quiet;
    hsize_t new_size = size + n;
    if (H5Dset_extent(dataset, &new_size) < 0) w.fail(std::string("cannot extend ") + what);
    Handle space(H5Dget_space(dataset));
    hsize_t start = size;
    H5Sselect_hyperslab(space, H5S_SELECT_SET, &start, nullptr, &n, nullptr);
    Handle mem(H5Screate_simple(1, &n, nullptr));
    if (H5Dwrite(dataset, mem_type, mem, space, H5P_DEFAULT, data) < 0)
      w.fail(std::string("cannot write ") + what + " (disk full?)");
    size = new_size;
  }
  void flush() {
    QuietErrors quiet;
    H5Dflush(dataset);
  }
};

Growing create_growing(hid_t loc, const std::string& name, hid_t file_type, hid_t mem_type, std::size_t element_size,
                       hsize_t chunk, const std::string& unit, const Where& w) {
  QuietErrors quiet;
  hsize_t zero = 0, unlimited = H5S_UNLIMITED;
  Handle space(H5Screate_simple(1, &zero, &unlimited));
  Handle dcpl(H5Pcreate(H5P_DATASET_CREATE));
  H5Pset_chunk(dcpl, 1, &chunk);
  Growing g;
  g.dataset = Handle(H5Dcreate2(loc, name.c_str(), file_type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT));
  if (!g.dataset.valid()) w.fail("cannot create dataset '" + name + "'");
  write_attr(g.dataset, "unit", unit, w);
  g.mem_type = mem_type;
  g.element_size = element_size;
  return g;
}

Handle fixed_string(std::size_t n) {
  Handle t(H5Tcopy(H5T_C_S1));
  H5Tset_size(t, n);
  H5Tset_strpad(t, H5T_STR_NULLTERM);
  return t;
}

}  // namespace

// A byte far beyond any HDF5 file: the writer holds an open-file-description write lock on it while
// it records, so that recover_partial() can tell a live recording from a dead one. HDF5 itself
// locks with flock(), which on Linux does not interact with these fcntl locks.
constexpr off_t live_lock_offset = off_t{1} << 62;

struct flock live_lock(short type) {
  struct flock l {};
  l.l_type = type;
  l.l_whence = SEEK_SET;
  l.l_start = live_lock_offset;
  l.l_len = 1;
  return l;
}

struct StreamWriter::Impl {
  fs::path final_path, partial;
  int live_lock_fd = -1;  // holds the live lock; closed (released) on close()
  Where where;
  StreamLayout layout;
  Handle file;
  Handle kind_type, detail_type;
  Growing time, sequence, status;
  std::vector<Growing> counts, values;
  Growing ev_time, ev_index, ev_count, ev_kind, ev_detail;
  // Buffers between flushes; no HDF5 call per frame.
  std::vector<double> b_time;
  std::vector<std::uint32_t> b_seq;
  std::vector<std::uint8_t> b_status;
  std::vector<std::vector<std::int32_t>> b_counts;
  std::vector<std::vector<double>> b_values;
  std::vector<Event> b_events;
  std::size_t frames = 0;
  bool closed = false;
};

StreamWriter::StreamWriter(const fs::path& path, const Metadata& metadata, const StreamLayout& layout)
    : impl_(std::make_unique<Impl>()) {
  auto& im = *impl_;
  const std::size_t nch = layout.channel_names.size();
  auto bad = [&](const std::string& m) { throw ConfigError(path.string() + ": " + m); };
  if (nch == 0) bad("a recording needs at least one channel");
  if (layout.channel_quantities.size() != nch || layout.channel_units.size() != nch ||
      layout.calibrated.size() != nch || layout.calibration_ids.size() != nch)
    bad("stream layout: every channel needs a quantity, unit, calibrated flag and calibration id");
  check_writable(path);
  im.final_path = path;
  im.partial = partial_path_for(path);
  im.where = Where{im.partial.string()};
  im.layout = layout;
  const Where& w = im.where;

  QuietErrors quiet;
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS));
  H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
  im.file = Handle(H5Fcreate(im.partial.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl));
  if (!im.file.valid()) w.fail("cannot create the recording file (permission or disk space?)");
  // A recording that cannot even start (a full disk) leaves no empty .partial file behind.
  try {
    Metadata md = metadata;
    if (md.run_id.empty()) md.run_id = make_run_id();
    md.software_version = std::string("silo ") + silo::version + " (" + silo::git_revision + ")";
    md.created_utc = utc_now_iso();
    write_root_attributes(im.file, w);
    write_root_identity(im.file, md, w);
    write_metadata_group(im.file, md, w);
    write_attr(im.file, "recording", std::string("live"), w);

    const hsize_t chunk = std::max<std::size_t>(64, layout.chunk_frames);
    Handle raw = create_group(im.file, "raw", w);
    write_attr(raw, "device", layout.device, w);
    write_attr(raw, "channels", layout.channel_names, w);
    write_scalar(raw, "nominal_rate", layout.nominal_rate_hz, "Hz", w);
    im.time = create_growing(raw, "time", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, sizeof(double), chunk, "s", w);
    im.sequence = create_growing(raw, "sequence", H5T_STD_U32LE, H5T_NATIVE_UINT32, 4, chunk, "1", w);
    im.status = create_growing(raw, "status", H5T_STD_U8LE, H5T_NATIVE_UINT8, 1, chunk, "1", w);
    im.b_counts.resize(nch);
    im.b_values.resize(nch);
    for (std::size_t c = 0; c < nch; ++c) {
      Handle cg = create_group(raw, layout.channel_names[c], w);
      write_attr(cg, "quantity", layout.channel_quantities[c], w);
      write_attr(cg, "calibration_id", layout.calibration_ids[c], w);
      im.counts.push_back(create_growing(cg, "counts", H5T_STD_I32LE, H5T_NATIVE_INT32, 4, chunk, "count", w));
      if (layout.calibrated[c])
        im.values.push_back(
            create_growing(cg, "value", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, 8, chunk, layout.channel_units[c], w));
      else
        im.values.emplace_back();
    }

    Handle ev = create_group(im.file, "events", w);
    im.kind_type = fixed_string(event_kind_length);
    im.detail_type = fixed_string(event_detail_length);
    im.ev_time = create_growing(ev, "time", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, 8, 256, "s", w);
    im.ev_index = create_growing(ev, "sample_index", H5T_STD_I64LE, H5T_NATIVE_INT64, 8, 256, "1", w);
    im.ev_count = create_growing(ev, "count", H5T_STD_I64LE, H5T_NATIVE_INT64, 8, 256, "1", w);
    im.ev_kind = create_growing(ev, "kind", im.kind_type, im.kind_type, event_kind_length, 256, "", w);
    im.ev_detail = create_growing(ev, "detail", im.detail_type, im.detail_type, event_detail_length, 256, "", w);
    {
      Handle snaps = create_group(im.file, "snapshots", w);
      write_attr(snaps, "count", 0LL, w);
    }
    if (H5Fstart_swmr_write(im.file) < 0) w.fail("cannot start SWMR writing");
    im.live_lock_fd = ::open(im.partial.c_str(), O_RDWR | O_CLOEXEC);
    if (im.live_lock_fd >= 0) {
      auto l = live_lock(F_WRLCK);
      ::fcntl(im.live_lock_fd, F_OFD_SETLK, &l);  // best effort: without it recover cannot tell a live file
    }
  } catch (...) {
    im.file = Handle();
    std::error_code ec;
    fs::remove(im.partial, ec);
    throw;
  }
}

StreamWriter::~StreamWriter() {
  if (!impl_ || impl_->closed) return;
  try {
    close();
  } catch (...) {
    // Keep the .partial file: it holds everything flushed so far.
  }
}

const fs::path& StreamWriter::partial_path() const { return impl_->partial; }
std::size_t StreamWriter::frames_written() const { return impl_->frames; }

void StreamWriter::append(std::span<const double> time, std::span<const std::uint32_t> sequence,
                          std::span<const std::uint8_t> status, std::span<const std::int32_t> counts,
                          std::span<const double> values) {
  auto& im = *impl_;
  const std::size_t n = time.size(), nch = im.layout.channel_names.size();
  if (sequence.size() != n || status.size() != n || counts.size() != n * nch ||
      (!values.empty() && values.size() != n * nch))
    throw ConfigError(im.where.file + ": append: frame arrays of inconsistent length");
  im.b_time.insert(im.b_time.end(), time.begin(), time.end());
  im.b_seq.insert(im.b_seq.end(), sequence.begin(), sequence.end());
  im.b_status.insert(im.b_status.end(), status.begin(), status.end());
  for (std::size_t f = 0; f < n; ++f)
    for (std::size_t c = 0; c < nch; ++c) {
      im.b_counts[c].push_back(counts[f * nch + c]);
      if (im.layout.calibrated[c]) im.b_values[c].push_back(values.empty() ? not_given : values[f * nch + c]);
    }
}

void StreamWriter::append_event(const Event& event) { impl_->b_events.push_back(event); }

void StreamWriter::flush() {
  auto& im = *impl_;
  if (im.closed) return;
  const Where& w = im.where;
  const hsize_t n = im.b_time.size();
  im.time.append(im.b_time.data(), n, w, "raw/time");
  im.sequence.append(im.b_seq.data(), n, w, "raw/sequence");
  im.status.append(im.b_status.data(), n, w, "raw/status");
  for (std::size_t c = 0; c < im.counts.size(); ++c) {
    im.counts[c].append(im.b_counts[c].data(), n, w, "raw counts");
    if (im.layout.calibrated[c]) im.values[c].append(im.b_values[c].data(), n, w, "raw values");
    im.b_counts[c].clear();
    im.b_values[c].clear();
  }
  im.frames += n;
  im.b_time.clear();
  im.b_seq.clear();
  im.b_status.clear();

  if (!im.b_events.empty()) {
    const hsize_t ne = im.b_events.size();
    std::vector<double> t;
    std::vector<std::int64_t> idx, cnt;
    std::vector<char> kind(ne * event_kind_length, '\0'), detail(ne * event_detail_length, '\0');
    for (std::size_t i = 0; i < ne; ++i) {
      const auto& e = im.b_events[i];
      t.push_back(e.time);
      idx.push_back(e.sample_index);
      cnt.push_back(e.count);
      std::memcpy(&kind[i * event_kind_length], e.kind.data(), std::min(e.kind.size(), event_kind_length - 1));
      std::memcpy(&detail[i * event_detail_length], e.detail.data(),
                  std::min(e.detail.size(), event_detail_length - 1));
    }
    im.ev_time.append(t.data(), ne, w, "events");
    im.ev_index.append(idx.data(), ne, w, "events");
    im.ev_count.append(cnt.data(), ne, w, "events");
    im.ev_kind.append(kind.data(), ne, w, "events");
    im.ev_detail.append(detail.data(), ne, w, "events");
    im.b_events.clear();
  }
  QuietErrors quiet;
  if (H5Fflush(im.file, H5F_SCOPE_GLOBAL) < 0) w.fail("cannot flush the recording (disk full?)");
  // H5Fflush hands the data to the kernel; fsync puts it on the disk (power cut).
  int fd = ::open(im.partial.c_str(), O_RDONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}

void StreamWriter::close() {
  auto& im = *impl_;
  if (im.closed) return;
  flush();
  im.time = {};
  im.sequence = {};
  im.status = {};
  im.counts.clear();
  im.values.clear();
  im.ev_time = {};
  im.ev_index = {};
  im.ev_count = {};
  im.ev_kind = {};
  im.ev_detail = {};
  {
    QuietErrors quiet;
    hid_t id = im.file.get();
    herr_t st = H5Fclose(id);
    im.file = Handle();
    im.closed = true;
    if (st < 0) im.where.fail("cannot close the recording (disk full?); the data stay in this .partial file");
  }
  {
    // Mark the recording complete (attributes cannot be added while SWMR writing).
    QuietErrors quiet;
    Handle fapl(H5Pcreate(H5P_FILE_ACCESS));
    H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
    Handle f(H5Fopen(im.partial.c_str(), H5F_ACC_RDWR, fapl));
    if (f.valid()) write_attr(f, "recording", std::string("complete"), im.where);
  }
  if (im.live_lock_fd >= 0) ::close(im.live_lock_fd);
  im.live_lock_fd = -1;
  std::error_code ec;
  fs::rename(im.partial, im.final_path, ec);
  if (ec) im.where.fail("cannot rename the finished recording to '" + im.final_path.string() + "': " + ec.message());
}

namespace {

// Appends one event to the /events datasets of a file opened read-write (not SWMR).
void append_event(hid_t file, const Event& e, const Where& w) {
  Handle ev(H5Gopen2(file, "events", H5P_DEFAULT));
  if (!ev.valid()) w.fail("has no /events group");
  auto one = [&](const char* name, hid_t mem_type, const void* data) {
    Handle ds(H5Dopen2(ev, name, H5P_DEFAULT));
    if (!ds.valid()) w.fail(std::string("has no /events/") + name);
    Handle space(H5Dget_space(ds));
    hsize_t n = 0;
    H5Sget_simple_extent_dims(space, &n, nullptr);
    hsize_t grown = n + 1, count = 1;
    if (H5Dset_extent(ds, &grown) < 0) w.fail(std::string("cannot extend /events/") + name);
    Handle fspace(H5Dget_space(ds));
    H5Sselect_hyperslab(fspace, H5S_SELECT_SET, &n, nullptr, &count, nullptr);
    Handle mem(H5Screate_simple(1, &count, nullptr));
    if (H5Dwrite(ds, mem_type, mem, fspace, H5P_DEFAULT, data) < 0) w.fail(std::string("cannot write /events/") + name);
  };
  auto text = [&](const char* name, const std::string& value, std::size_t length) {
    std::vector<char> buf(length, '\0');
    std::memcpy(buf.data(), value.data(), std::min(value.size(), length - 1));
    Handle type = fixed_string(length);
    one(name, type, buf.data());
  };
  one("time", H5T_NATIVE_DOUBLE, &e.time);
  one("sample_index", H5T_NATIVE_INT64, &e.sample_index);
  one("count", H5T_NATIVE_INT64, &e.count);
  text("kind", e.kind, event_kind_length);
  text("detail", e.detail, event_detail_length);
}

}  // namespace

RecoverReport recover_partial(const fs::path& partial) {
  const Where w{partial.string()};
  std::error_code ec;
  if (partial.extension() != ".partial")
    w.fail("not a .partial file; silo recover turns the .partial file of an interrupted recording into a results file");
  if (!fs::is_regular_file(partial, ec)) w.fail("no such file");
  RecoverReport report;
  report.output = fs::path(partial).replace_extension();
  if (fs::exists(report.output, ec))
    w.fail("cannot recover: '" + report.output.string() + "' exists; move it away first (it is never replaced)");
  {
    // A recorder that is still running holds the live lock.
    const int fd = ::open(partial.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) w.fail(std::string("cannot open: ") + std::strerror(errno));
    auto l = live_lock(F_WRLCK);
    const bool live = ::fcntl(fd, F_OFD_GETLK, &l) == 0 && l.l_type != F_UNLCK;
    ::close(fd);
    if (live) w.fail("a recorder is still writing this file; stop it (Ctrl-C) instead of recovering");
  }
  {
    QuietErrors quiet;
    if (H5Fis_hdf5(partial.c_str()) <= 0) w.fail("not an HDF5 file (or truncated before its first flush)");
    Handle fapl(H5Pcreate(H5P_FILE_ACCESS));
    H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
    // HDF5's own switch for what `h5clear -s` does: open a file whose writer died, clearing the mark.
    hbool_t clear = true;
    if (H5Pset(fapl, "clear_status_flags", &clear) < 0) w.fail("this HDF5 library cannot clear the open-writer mark");
    Handle file(H5Fopen(partial.c_str(), H5F_ACC_RDWR, fapl));
    if (!file.valid()) w.fail("cannot open it to recover (damaged, or not a recording)");
    const auto name = read_attr_string(file, "format_name", w);
    if (!name || *name != format_name) w.fail("an HDF5 file, but not a silo results file");
    const auto state = read_attr_string(file, "recording", w);
    report.was_live = state.value_or("live") != "complete";
    {
      Handle time(H5Dopen2(file, "raw/time", H5P_DEFAULT));
      if (!time.valid()) w.fail("has no /raw/time: not a recording");
      Handle space(H5Dget_space(time));
      hsize_t n = 0;
      H5Sget_simple_extent_dims(space, &n, nullptr);
      report.frames = n;
      if (n > 0) {
        hsize_t last = n - 1, count = 1;
        H5Sselect_hyperslab(space, H5S_SELECT_SET, &last, nullptr, &count, nullptr);
        Handle mem(H5Screate_simple(1, &count, nullptr));
        H5Dread(time, H5T_NATIVE_DOUBLE, mem, space, H5P_DEFAULT, &report.duration_s);
      }
    }
    if (report.was_live) {
      Event e;
      e.kind = "recovered";
      e.time = report.duration_s;
      e.sample_index = static_cast<std::int64_t>(report.frames);
      e.count = static_cast<std::int64_t>(report.frames);
      char detail[200];
      std::snprintf(detail, sizeof detail,
                    "the recording ended without closing (crash, kill, power cut); silo recover kept %zu frames "
                    "to t = %.6g s, the last flush",
                    report.frames, report.duration_s);
      e.detail = detail;
      append_event(file, e, w);
    }
    write_attr(file, "recording", std::string(report.was_live ? "recovered" : "complete"), w);
    hid_t id = file.get();
    const herr_t st = H5Fclose(id);
    file = Handle();
    if (st < 0) w.fail("cannot close the recovered file (disk full?); it stays as it was");
  }
  fs::rename(partial, report.output, ec);
  if (ec) w.fail("cannot rename to '" + report.output.string() + "': " + ec.message());
  return report;
}

}  // namespace silo::results
