// Whole-file and incremental writing: a temporary file beside the target, renamed on commit, so a
// failed or interrupted write never leaves a half file under the final name.
#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>

#include "detail/layout.hpp"
#include "silo/core/version.hpp"

namespace silo::results {

namespace fs = std::filesystem;
using namespace detail;

namespace {
fs::path temporary_name(const fs::path& path) {
  static std::atomic<unsigned> counter{0};
  fs::path dir = path.parent_path();
  // Built step by step: GCC 12 warns falsely (-Wrestrict) on "." + std::string.
  std::string name(1, '.');
  name.append(path.filename().string()).append(".tmp-").append(std::to_string(::getpid()));
  name.append("-").append(std::to_string(counter++));
  return dir.empty() ? fs::path(name) : dir / name;
}

void fsync_path(const fs::path& p) {
  int fd = ::open(p.c_str(), O_RDONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}
}  // namespace

struct Writer::Impl {
  fs::path final_path, temp_path;
  Where where;
  Handle file;
  bool metadata_written = false;
  bool committed = false;
  std::size_t snapshots = 0;
  Handle tables, fields, snaps, fits;

  hid_t group(Handle& h, const char* name) {
    if (!h.valid()) h = create_group(file, name, where);
    return h;
  }
};

Writer::Writer(const fs::path& path) : impl_(std::make_unique<Impl>()) {
  check_writable(path);
  impl_->final_path = path;
  impl_->temp_path = temporary_name(path);
  impl_->where = Where{path.string()};
  QuietErrors quiet;
  // The HDF5 1.8 file format and later checksum the superblock and every object header (HDF5's
  // default, the 1.0 format, checksums nothing): a damaged header is then an error on reading.
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS));
  H5Pset_libver_bounds(fapl, H5F_LIBVER_V18, H5F_LIBVER_LATEST);
  impl_->file = Handle(H5Fcreate(impl_->temp_path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl));
  if (!impl_->file.valid()) impl_->where.fail("cannot create the file (permission or disk space?)");
  write_root_attributes(impl_->file, impl_->where);
}

Writer::~Writer() {
  if (!impl_ || impl_->committed) return;
  impl_->tables.reset();
  impl_->fields.reset();
  impl_->snaps.reset();
  impl_->fits.reset();
  impl_->file.reset();
  std::error_code ec;
  fs::remove(impl_->temp_path, ec);
}

const fs::path& Writer::path() const { return impl_->final_path; }

void Writer::write_metadata(const Metadata& metadata) {
  if (impl_->metadata_written) impl_->where.fail("internal: metadata written twice");
  Metadata md = metadata;
  if (md.run_id.empty()) md.run_id = make_run_id();
  md.software_version = std::string("silo ") + silo::version + " (" + silo::git_revision + ")";
  md.created_utc = utc_now_iso();
  write_root_identity(impl_->file, md, impl_->where);
  write_metadata_group(impl_->file, md, impl_->where);
  impl_->metadata_written = true;
}

void Writer::write_raw(const RawRecording& raw) { write_raw_group(impl_->file, raw, impl_->where); }

void Writer::write_table(const std::string& name, const Table& table) {
  if (name == "discharge" || name == "filling")
    write_table_group(impl_->file, name, table, impl_->where);
  else
    write_table_group(impl_->group(impl_->tables, "tables"), name, table, impl_->where);
}

void Writer::write_events(const std::vector<Event>& events) { write_events_group(impl_->file, events, impl_->where); }

void Writer::write_fields(const FieldSet& fieldset) {
  write_fieldset_group(impl_->group(impl_->fields, "fields"), fieldset, impl_->where);
}

void Writer::append_snapshot(const Snapshot& snapshot) {
  write_snapshot_group(impl_->group(impl_->snaps, "snapshots"), snapshot_name(impl_->snapshots), snapshot,
                       impl_->where);
  ++impl_->snapshots;
}

void Writer::write_fit(const FitRecord& fit) { write_fit_group(impl_->group(impl_->fits, "fits"), fit, impl_->where); }

void Writer::commit() {
  auto& im = *impl_;
  if (im.committed) return;
  if (!im.metadata_written) im.where.fail("internal: a results file needs its metadata before commit");
  if (!exists(im.file, "events")) write_events_group(im.file, {}, im.where);
  write_attr(im.group(im.snaps, "snapshots"), "count", static_cast<long long>(im.snapshots), im.where);
  im.tables.reset();
  im.fields.reset();
  im.snaps.reset();
  im.fits.reset();
  {
    QuietErrors quiet;
    if (H5Fflush(im.file, H5F_SCOPE_GLOBAL) < 0) im.where.fail("cannot flush the file (disk full?)");
    hid_t id = im.file.get();
    // Close explicitly to see the error; Handle would swallow it.
    herr_t st = H5Fclose(id);
    im.file = Handle();
    if (st < 0) im.where.fail("cannot close the file (disk full?)");
  }
  fsync_path(im.temp_path);
  std::error_code ec;
  fs::rename(im.temp_path, im.final_path, ec);
  if (ec) im.where.fail("cannot move the finished file into place: " + ec.message());
  fsync_path(im.final_path.parent_path().empty() ? fs::path(".") : im.final_path.parent_path());
  im.committed = true;
}

void write(const fs::path& path, const Run& run) {
  Writer w(path);
  w.write_metadata(run.metadata);
  if (run.raw) w.write_raw(*run.raw);
  if (run.discharge) w.write_table("discharge", *run.discharge);
  if (run.filling) w.write_table("filling", *run.filling);
  for (const auto& [name, t] : run.tables) {
    if (name == "discharge" || name == "filling")
      throw FormatError(path.string() + ": '" + name + "' is reserved; use Run::" + name);
    w.write_table(name, t);
  }
  w.write_events(run.events);
  for (const auto& f : run.fields) w.write_fields(f);
  for (const auto& s : run.snapshots) w.append_snapshot(s);
  for (const auto& f : run.fits) w.write_fit(f);
  w.commit();
}

}  // namespace silo::results
