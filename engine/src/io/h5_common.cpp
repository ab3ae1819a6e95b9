#include "h5_common.h"

#include "hopper/hash.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <fstream>
#include <unistd.h>

namespace hopper::io::h5 {

/// Silences HDF5's own error printing (we report errors ourselves). Per thread: Debian's
/// libhdf5 is built thread-safe, with an error stack per thread.
void quiet() {
    thread_local bool done = false;
    if (!done) { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); done = true; }
}

hid_t lcpl_intermediate() {
    static hid_t p = [] { hid_t l = H5Pcreate(H5P_LINK_CREATE); H5Pset_create_intermediate_group(l, 1); return l; }();
    return p;
}

hid_t open_read_only(const fs::path& path) {
    static hid_t fapl = [] {
        const hid_t f = H5Pcreate(H5P_FILE_ACCESS);
#if H5_VERSION_GE(1, 10, 7)
        if (f >= 0) H5Pset_file_locking(f, false, true);
#endif
        return f;
    }();
    return H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl >= 0 ? fapl : H5P_DEFAULT);
}

bool attr_string(hid_t obj, const char* name, const std::string& value) {
    H type(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(type, value.size() + 1);  // with its terminating NUL
    H5Tset_cset(type, H5T_CSET_UTF8);
    H space(H5Screate(H5S_SCALAR), H5Sclose);
    if (H5Aexists(obj, name) > 0) H5Adelete(obj, name);
    H a(H5Acreate2(obj, name, type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    if (!a.ok()) return false;
    return H5Awrite(a, type, value.c_str()) >= 0;
}


bool read_attr_double(hid_t obj, const char* name, double& out) {
    if (H5Aexists(obj, name) <= 0) return false;
    H a(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
    return a.ok() && H5Aread(a, H5T_NATIVE_DOUBLE, &out) >= 0;
}

bool read_attr_string(hid_t obj, const char* name, std::string& out) {
    if (H5Aexists(obj, name) <= 0) return false;
    H a(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
    H type(H5Aget_type(a), H5Tclose);
    const std::size_t n = H5Tget_size(type);
    if (H5Tget_class(type) != H5T_STRING || H5Tis_variable_str(type) > 0) return false;
    std::string s(n, '\0');
    if (H5Aread(a, type, s.data()) < 0) return false;  // the file's own type: no cset conversion
    while (!s.empty() && s.back() == '\0') s.pop_back();
    out = s;
    return true;
}

bool write_string_dataset(hid_t loc, const std::string& name, const std::string& value) {
    H type(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(type, value.size() + 1);  // with its terminating NUL
    H5Tset_cset(type, H5T_CSET_UTF8);
    H space(H5Screate(H5S_SCALAR), H5Sclose);
    if (H5Lexists(loc, name.c_str(), H5P_DEFAULT) > 0) H5Ldelete(loc, name.c_str(), H5P_DEFAULT);
    H d(H5Dcreate2(loc, name.c_str(), type, space, lcpl_intermediate(), H5P_DEFAULT, H5P_DEFAULT), H5Dclose);
    if (!d.ok()) return false;
    return H5Dwrite(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, value.c_str()) >= 0;
}

bool write_array(hid_t loc, const std::string& name, hid_t mtype, hid_t ftype, std::size_t rows, std::size_t cols,
                 const void* data, bool compress) {
    hsize_t dims[2] = {rows, cols};
    const int rank = cols == 1 ? 1 : 2;
    H space(H5Screate_simple(rank, dims, nullptr), H5Sclose);
    H dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    if (compress && rows > 0) {
        hsize_t chunk[2] = {std::min<hsize_t>(rows, 16384), cols};
        H5Pset_chunk(dcpl, rank, chunk);
        H5Pset_shuffle(dcpl);
        H5Pset_deflate(dcpl, 4);
    }
    if (H5Lexists(loc, name.c_str(), H5P_DEFAULT) > 0) H5Ldelete(loc, name.c_str(), H5P_DEFAULT);
    H d(H5Dcreate2(loc, name.c_str(), ftype, space, lcpl_intermediate(), dcpl, H5P_DEFAULT), H5Dclose);
    if (!d.ok()) return false;
    if (rows * cols == 0) return true;
    return H5Dwrite(d, mtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) >= 0;
}

/// write_array and the checksum of the data as stored (FNV-1a of `bytes`: the memory type is
/// the file's, little-endian), checked by read_dataset.
bool write_array_summed(hid_t loc, const std::string& name, hid_t mtype, hid_t ftype, std::size_t rows,
                        std::size_t cols, const void* data, std::size_t bytes) {
    if (!write_array(loc, name, mtype, ftype, rows, cols, data, true)) return false;
    H d(H5Dopen2(loc, name.c_str(), H5P_DEFAULT), H5Dclose);
    return d.ok() && attr_num<unsigned long long>(d, "fnv1a", fnv1a(data, bytes), H5T_NATIVE_ULLONG);
}

bool fsync_path(const fs::path& p, bool dir) {
    const int fd = ::open(p.c_str(), dir ? O_RDONLY | O_DIRECTORY : O_RDONLY);
    if (fd < 0) return false;
    const bool ok = ::fsync(fd) == 0;
    ::close(fd);
    return ok;
}

std::uint64_t hash_after_block(std::istream& in) {
    in.clear();
    in.seekg(std::streamoff(kUserBlock));
    std::uint64_t h = kFnvOffset;
    static thread_local char buf[1 << 16];
    while (in) {
        in.read(buf, sizeof buf);
        h = fnv1a(buf, std::size_t(in.gcount()), h);
    }
    return h;
}

bool write_block_tag(const fs::path& f, const std::string& tag, std::string& err) {
    std::fstream io(f, std::ios::in | std::ios::out | std::ios::binary);
    if (!io) { err = "cannot reopen " + f.string(); return false; }
    std::string block = tag;
    block.resize(64, '\0');  // (the old tag's digits are overwritten)
    io.seekp(0);
    io.write(block.data(), std::streamsize(block.size()));
    io.flush();
    if (!io) { err = "cannot write the user block of " + f.string(); return false; }
    return true;
}

bool seal_file(const fs::path& f, const char* tag, std::string& err) {
    std::ifstream in(f, std::ios::binary);
    if (!in) { err = "cannot reopen " + f.string(); return false; }
    const std::uint64_t h = hash_after_block(in);
    in.close();
    char text[64];
    std::snprintf(text, sizeof text, "%s%016llx\n", tag, (unsigned long long)h);
    return write_block_tag(f, text, err);
}

Seal read_seal(const fs::path& f, const char* tag, std::string& why) {
    std::ifstream in(f, std::ios::binary);
    char head[kUserBlock] = {};
    in.read(head, sizeof head);
    const bool has_block = in.gcount() == std::streamsize(kUserBlock);
    char sig[8] = {};
    in.read(sig, 8);
    const bool hdf_at_512 = in.gcount() == 8 && std::memcmp(sig, "\x89HDF\r\n\x1a\n", 8) == 0;
    const std::size_t tag_len = std::strlen(tag);
    if (has_block && std::memcmp(head, tag, tag_len) == 0) {
        char* end = nullptr;
        const unsigned long long want = std::strtoull(head + tag_len, &end, 16);
        if (end != head + tag_len + 16 || *end != '\n') { why = "its checksum is unreadable (damaged)"; return Seal::damaged; }
        if (hash_after_block(in) != want) { why = "its checksum differs (the file is damaged or cut short)"; return Seal::damaged; }
        return Seal::sealed;
    }
    if (has_block && tag == kRunTag && std::memcmp(head, kRunOpenTag, sizeof kRunOpenTag - 1) == 0) return Seal::open;
    // Another of hopperdem's files (a run file given as a checkpoint): its format attribute says so.
    if (has_block && hdf_at_512 && tag == kCheckpointTag &&
        (std::memcmp(head, kRunTag, sizeof kRunTag - 1) == 0 || std::memcmp(head, kRunOpenTag, sizeof kRunOpenTag - 1) == 0))
        return Seal::legacy;
    // A user block without its tag is a damaged one; anything else (a file of the format's
    // first versions, with the HDF5 signature at 0, or not HDF5 at all) is left to the library.
    if (hdf_at_512) { why = "its user block holds no checksum (damaged)"; return Seal::damaged; }
    return Seal::legacy;
}

}  // namespace hopper::io::h5
