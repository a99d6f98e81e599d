#include "detail/heap_guard.hpp"

#include <H5FDsec2.h>

#include <algorithm>
#include <cstring>
#include <iterator>

namespace silo::results::detail {
namespace {

// Layout of a global heap collection (HDF5 file format spec, "Global Heap"), with the 8-byte
// lengths of every file silo writes: "GCOL", version 1, 3 reserved bytes, collection size (8),
// then objects of a 16-byte header (index 2, reference count 2, reserved 4, size 8) and their data
// padded to 8 bytes. Index 0 is the free space, whose size includes its header and is not padded.
constexpr std::size_t kHeader = 16;
constexpr std::size_t kObjectHeader = 16;

std::uint64_t le(const unsigned char* p, int bytes) {
  std::uint64_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

thread_local std::optional<std::string> g_damage;

// The guard's file: HDF5's public part first (HDF5 fills it in), then the sec2 file it forwards to.
struct GuardFile {
  H5FD_t pub;
  H5FD_t* inner;
};

H5FD_t* inner_of(const H5FD_t* f) { return reinterpret_cast<const GuardFile*>(f)->inner; }

hid_t sec2_fapl() {
  static hid_t fapl = [] {
    hid_t p = H5Pcreate(H5P_FILE_ACCESS);
    H5Pset_fapl_sec2(p);
    return p;
  }();
  return fapl;
}

H5FD_t* guard_open(const char* name, unsigned flags, hid_t /*fapl*/, haddr_t maxaddr) {
  H5FD_t* inner = H5FDopen(name, flags, sec2_fapl(), maxaddr);
  if (!inner) return nullptr;
  auto* f = new GuardFile{};
  f->inner = inner;
  return &f->pub;
}

herr_t guard_close(H5FD_t* file) {
  auto* f = reinterpret_cast<GuardFile*>(file);
  herr_t st = H5FDclose(f->inner);
  delete f;
  return st;
}

int guard_cmp(const H5FD_t* a, const H5FD_t* b) { return H5FDcmp(inner_of(a), inner_of(b)); }

herr_t guard_query(const H5FD_t* file, unsigned long* flags) {
  // HDF5 also asks the driver class without a file (H5FDdriver_query): answer as sec2 does.
  if (!file) return H5FDdriver_query(H5FD_SEC2, flags);
  return H5FDquery(inner_of(file), flags) < 0 ? -1 : 0;
}

haddr_t guard_get_eoa(const H5FD_t* file, H5FD_mem_t type) { return H5FDget_eoa(inner_of(file), type); }
herr_t guard_set_eoa(H5FD_t* file, H5FD_mem_t type, haddr_t addr) { return H5FDset_eoa(inner_of(file), type, addr); }
haddr_t guard_get_eof(const H5FD_t* file, H5FD_mem_t type) { return H5FDget_eof(inner_of(file), type); }
herr_t guard_get_handle(H5FD_t* file, hid_t fapl, void** handle) {
  return H5FDget_vfd_handle(inner_of(file), fapl, handle);
}

herr_t guard_read(H5FD_t* file, H5FD_mem_t type, hid_t dxpl, haddr_t addr, size_t size, void* buf) {
  if (H5FDread(inner_of(file), type, dxpl, addr, size, buf) < 0) return -1;
  // HDF5 reads a global heap collection as raw data (H5F_block_read maps GHEAP to DRAW), at the
  // collection's address: a read that starts with the signature and version is one.
  const auto* p = static_cast<const unsigned char*>(buf);
  if ((type == H5FD_MEM_DRAW || type == H5FD_MEM_GHEAP) && size >= kHeader && std::memcmp(p, "GCOL", 4) == 0 &&
      p[4] == 1) {
    if (auto why = check_global_heap(p, size, addr)) {
      if (!g_damage) g_damage = std::move(why);
      return -1;
    }
  }
  return 0;
}

herr_t guard_write(H5FD_t* file, H5FD_mem_t type, hid_t dxpl, haddr_t addr, size_t size, const void* buf) {
  return H5FDwrite(inner_of(file), type, dxpl, addr, size, buf);
}
herr_t guard_flush(H5FD_t* file, hid_t dxpl, hbool_t closing) { return H5FDflush(inner_of(file), dxpl, closing); }
herr_t guard_truncate(H5FD_t* file, hid_t dxpl, hbool_t closing) { return H5FDtruncate(inner_of(file), dxpl, closing); }
herr_t guard_lock(H5FD_t* file, hbool_t rw) { return H5FDlock(inner_of(file), rw); }
herr_t guard_unlock(H5FD_t* file) { return H5FDunlock(inner_of(file)); }

hid_t guard_driver() {
  static hid_t id = [] {
    static H5FD_class_t cls{};
    cls.name = "silo_heap_guard";
    cls.maxaddr = (static_cast<haddr_t>(1) << (8 * sizeof(off_t) - 1)) - 1;
    cls.fc_degree = H5F_CLOSE_WEAK;
    cls.open = guard_open;
    cls.close = guard_close;
    cls.cmp = guard_cmp;
    cls.query = guard_query;
    cls.get_eoa = guard_get_eoa;
    cls.set_eoa = guard_set_eoa;
    cls.get_eof = guard_get_eof;
    cls.get_handle = guard_get_handle;
    cls.read = guard_read;
    cls.write = guard_write;
    cls.flush = guard_flush;
    cls.truncate = guard_truncate;
    cls.lock = guard_lock;
    cls.unlock = guard_unlock;
    const H5FD_mem_t dichotomy[H5FD_MEM_NTYPES] = H5FD_FLMAP_DICHOTOMY;  // as sec2
    std::copy(std::begin(dichotomy), std::end(dichotomy), std::begin(cls.fl_map));
    return H5FDregister(&cls);
  }();
  return id;
}

}  // namespace

std::optional<std::string> check_global_heap(const unsigned char* image, std::size_t len, std::uint64_t addr) {
  if (len < kHeader) return std::nullopt;
  const std::string where = "global heap collection at byte " + std::to_string(addr);
  const std::uint64_t end = le(image + 8, 8);
  if (end < kHeader) return where + " claims " + std::to_string(end) + " bytes, less than its own header";
  const std::uint64_t seen = std::min<std::uint64_t>(end, len);
  std::uint64_t p = kHeader;
  while (p < end) {
    if (end - p < kObjectHeader) break;   // a tail too short for an object: free space
    if (seen - p < kObjectHeader) break;  // beyond this (speculative) read: checked on the full read
    const auto index = le(image + p, 2);
    const std::uint64_t size = le(image + p + 8, 8);
    const std::string object = "object " + std::to_string(index) + " at byte " + std::to_string(addr + p);
    std::uint64_t need = 0;
    if (index > 0) {
      if (size > end - p - kObjectHeader)
        return where + ": " + object + " claims " + std::to_string(size) + " bytes, more than the collection holds";
      need = kObjectHeader + (size + 7) / 8 * 8;
    } else {
      if (size == 0) return where + ": free-space object of size 0 at byte " + std::to_string(addr + p);
      if (size > end - p)
        return where + ": free space at byte " + std::to_string(addr + p) + " claims " + std::to_string(size) +
               " bytes, more than the collection holds";
      need = size;
    }
    p += need;
  }
  return std::nullopt;
}

hid_t guarded_fapl(bool latest_format) {
  hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  if (fapl < 0) return fapl;
  if (latest_format) H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
  const hid_t driver = guard_driver();
  if (driver < 0 || H5Pset_driver(fapl, driver, nullptr) < 0) {
    H5Pclose(fapl);
    return -1;
  }
  return fapl;
}

std::optional<std::string> take_heap_damage() {
  std::optional<std::string> d;
  d.swap(g_damage);
  return d;
}

}  // namespace silo::results::detail
