#include "hopper/io/h5.h"

#include "hopper/hash.h"
#include "hopper/io/files.h"

#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <csignal>
#include <sys/wait.h>
#include <unistd.h>

namespace hopper::io {

namespace {

/// Closes an HDF5 handle at the end of a scope.
struct H {
    hid_t id = -1;
    herr_t (*close)(hid_t) = nullptr;
    H(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {}
    ~H() { if (id >= 0 && close) close(id); }
    H(const H&) = delete;
    H& operator=(const H&) = delete;
    operator hid_t() const { return id; }
    bool ok() const { return id >= 0; }
};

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

hid_t mem_type(Archive::Type t) {
    switch (t) {
        case Archive::Type::f64: return H5T_NATIVE_DOUBLE;
        case Archive::Type::u64: return H5T_NATIVE_UINT64;
        case Archive::Type::i64: return H5T_NATIVE_INT64;
        case Archive::Type::u32: return H5T_NATIVE_UINT32;
        case Archive::Type::u16: return H5T_NATIVE_UINT16;
        case Archive::Type::u8: case Archive::Type::text: return H5T_NATIVE_UINT8;
    }
    return H5T_NATIVE_UINT8;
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

template <class T>
bool attr_num(hid_t obj, const char* name, T value, hid_t type) {
    H space(H5Screate(H5S_SCALAR), H5Sclose);
    if (H5Aexists(obj, name) > 0) H5Adelete(obj, name);
    H a(H5Acreate2(obj, name, type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    return a.ok() && H5Awrite(a, type, &value) >= 0;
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

/// A string dataset (fixed length, UTF-8), readable by h5py as bytes.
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

/// A numeric dataset of rows x cols; chunked and compressed when `compress` and not empty.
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

std::string group_name(std::size_t index) {
    std::ostringstream o;
    o << "/snapshots/" << std::setw(6) << std::setfill('0') << index;
    return o.str();
}

/// The checksum of a group's numeric attributes (names and values, in name order), but
/// attrs_fnv1a itself, where it is kept ("/hopper", "/psd").
herr_t hash_attribute(hid_t loc, const char* name, const H5A_info_t*, void* data) {
    if (std::strcmp(name, "attrs_fnv1a") == 0) return 0;
    auto* h = static_cast<std::uint64_t*>(data);
    double v = 0;
    H a(H5Aopen(loc, name, H5P_DEFAULT), H5Aclose);
    if (!a.ok() || H5Aread(a, H5T_NATIVE_DOUBLE, &v) < 0) return -1;
    *h = fnv1a(&v, sizeof v, fnv1a(std::string_view(name), *h));
    return 0;
}

bool attributes_hash(hid_t obj, std::uint64_t& h) {
    h = kFnvOffset;
    hsize_t at = 0;
    return H5Aiterate2(obj, H5_INDEX_NAME, H5_ITER_INC, &at, hash_attribute, &h) >= 0;
}

/// The checksum of a snapshot's attributes (time, index, step, time since opening, discharged
/// mass, count, phase), kept beside them as "meta_fnv1a".
std::uint64_t snapshot_meta_hash(const SnapshotInfo& s) {
    const double v[6] = {s.time, double(s.index), double(s.step), s.time_since_open, s.discharged_mass, double(s.count)};
    return fnv1a(s.phase, fnv1a(v, sizeof v));
}

bool read_snapshot_info(hid_t file, const std::string& group, SnapshotInfo& s) {
    H g(H5Gopen2(file, group.c_str(), H5P_DEFAULT), H5Gclose);
    if (!g.ok()) return false;
    s.group = group;
    // A damaged attribute (non-finite, negative, beyond 2^53) leaves the snapshot out of the index.
    auto count_ok = [](double v) { return std::isfinite(v) && v >= 0 && v <= 9007199254740992.0; };
    double v = 0;
    if (!read_attr_double(g, "time_s", s.time) || !std::isfinite(s.time)) return false;
    if (read_attr_double(g, "index", v)) { if (!count_ok(v)) return false; s.index = std::size_t(v); }
    if (read_attr_double(g, "step", v)) { if (!count_ok(v)) return false; s.step = std::uint64_t(v); }
    read_attr_double(g, "time_since_open_s", s.time_since_open);
    read_attr_double(g, "discharged_mass_kg", s.discharged_mass);
    if (!std::isfinite(s.time_since_open) || !std::isfinite(s.discharged_mass)) return false;
    if (read_attr_double(g, "count", v)) { if (!count_ok(v)) return false; s.count = std::size_t(v); }
    read_attr_string(g, "phase", s.phase);
    if (H5Aexists(g, "meta_fnv1a") > 0) {  // (files written from session 9 on)
        H a(H5Aopen(g, "meta_fnv1a", H5P_DEFAULT), H5Aclose);
        unsigned long long want = 0;
        if (!a.ok() || H5Aread(a, H5T_NATIVE_ULLONG, &want) < 0 || want != snapshot_meta_hash(s)) return false;
    }
    return true;
}

/// The snapshots of a run file, in order; `bad` receives the first group whose attributes are
/// damaged (left out of the list), or stays empty.
std::vector<SnapshotInfo> read_index(hid_t file, std::string& bad) {
    std::vector<SnapshotInfo> out;
    if (H5Lexists(file, "/snapshots", H5P_DEFAULT) <= 0) return out;
    H g(H5Gopen2(file, "/snapshots", H5P_DEFAULT), H5Gclose);
    H5G_info_t info{};
    if (!g.ok() || H5Gget_info(g, &info) < 0) return out;
    // A damaged link count (the fuzzer's run files) must not become 2^64 calls: the names are
    // read until the first that fails.
    std::vector<std::string> names;
    for (hsize_t k = 0; k < info.nlinks; ++k) {
        char buf[64];
        if (H5Lget_name_by_idx(g, ".", H5_INDEX_NAME, H5_ITER_INC, k, buf, sizeof buf, H5P_DEFAULT) <= 0) break;
        names.push_back(buf);
    }
    for (const auto& n : names) {
        SnapshotInfo s;
        if (read_snapshot_info(file, "/snapshots/" + n, s)) out.push_back(s);
        else if (bad.empty()) bad = "/snapshots/" + n;
    }
    return out;
}

}  // namespace

// ---- checkpoints ----------------------------------------------------------------------------

namespace {
// The whole file's checksum, in a 512-byte user block in front of the HDF5 data (which the
// library skips): "<tag>fnv1a XXXXXXXXXXXXXXXX\n" over every byte after it. A damaged file is
// refused before HDF5 parses it: the library's own reader can fail on damaged object headers
// (a use-after-free in H5Aexists found by the fuzzer under ASan) or loop on a damaged count.
constexpr std::size_t kUserBlock = 512;
const char kCheckpointTag[] = "hopperdem-checkpoint fnv1a ";
const char kRunTag[] = "hopperdem-run fnv1a ";
/// A run file being written (or left by a kill): parsed, its datasets' checksums checked.
const char kRunOpenTag[] = "hopperdem-run open\n";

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

enum class Seal { legacy, open, sealed, damaged };

/// What a file's user block says: legacy (no user block: written before the seals; a
/// checkpoint without one is taken as it is), open (a run file being written), sealed (the
/// checksum holds), damaged (`why` says how).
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

/// "" when a checkpoint's checksum holds (or it has none: written before session 8), else why not.
std::string check_seal(const fs::path& f) {
    std::string why;
    return read_seal(f, kCheckpointTag, why) == Seal::damaged ? why : "";
}

}  // namespace

bool write_checkpoint(const Archive& ar, const fs::path& path, std::string& err) {
    quiet();
    const fs::path tmp = path.string() + ".tmp";
    {
        H fcpl(H5Pcreate(H5P_FILE_CREATE), H5Pclose);
        H5Pset_userblock(fcpl, kUserBlock);
        H f(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, fcpl, H5P_DEFAULT), H5Fclose);
        if (!f.ok()) { err = "cannot create " + tmp.string(); return false; }
        attr_string(f, "format", "hopperdem-checkpoint");
        attr_num<int>(f, "format_version", 1, H5T_NATIVE_INT);
        for (const auto& [name, e] : ar.entries()) {
            const hid_t t = mem_type(e.type);
            if (!write_array(f, name, t, t, e.rows, e.cols, e.bytes.data(), false)) {
                err = "cannot write entry " + name + " to " + tmp.string();
                return false;
            }
            H d(H5Dopen2(f, name.c_str(), H5P_DEFAULT), H5Dclose);
            attr_num<int>(d, "archive_type", int(e.type), H5T_NATIVE_INT);
            attr_num<unsigned long long>(d, "rows", e.rows, H5T_NATIVE_ULLONG);
            // The entry's bytes' FNV-1a: a flipped bit is refused on reading, never resumed.
            attr_num<unsigned long long>(d, "fnv1a", fnv1a(e.bytes.data(), e.bytes.size()), H5T_NATIVE_ULLONG);
        }
        // "complete" last: a file without it was cut short (never renamed into place anyway).
        attr_num<int>(f, "complete", 1, H5T_NATIVE_INT);
        if (H5Fflush(f, H5F_SCOPE_GLOBAL) < 0) { err = "cannot flush " + tmp.string(); return false; }
    }
    if (!seal_file(tmp, kCheckpointTag, err)) return false;
    if (!fsync_path(tmp, false)) { err = "cannot fsync " + tmp.string(); return false; }
    std::error_code ec;
    fs::rename(tmp, path, ec);
    if (ec) { err = "cannot rename " + tmp.string() + ": " + ec.message(); return false; }
    fsync_path(path.parent_path().empty() ? fs::path(".") : path.parent_path(), true);
    return true;
}

namespace {
struct VisitCtx {
    Archive* ar;
    std::string err;
    std::uintmax_t file_bytes = 0;  ///< the entries are stored whole (no compression): none is larger
};
herr_t visit_entry_unguarded(hid_t obj, const char* name, const H5O_info_t* info, VisitCtx* ctx);
// HDF5 calls this from C: nothing may be thrown through it (a damaged file's sizes, say).
herr_t visit_entry(hid_t obj, const char* name, const H5O_info_t* info, void* data) {
    auto* ctx = static_cast<VisitCtx*>(data);
    try {
        return visit_entry_unguarded(obj, name, info, ctx);
    } catch (const std::exception& e) {
        ctx->err = std::string("cannot read entry ") + name + " (" + e.what() + ")";
        return -1;
    }
}
herr_t visit_entry_unguarded(hid_t obj, const char* name, const H5O_info_t* info, VisitCtx* ctx) {
    if (info->type != H5O_TYPE_DATASET) return 0;
    H d(H5Dopen2(obj, name, H5P_DEFAULT), H5Dclose);
    int type = -1;
    if (H5Aexists(d, "archive_type") <= 0) return 0;
    {
        H a(H5Aopen(d, "archive_type", H5P_DEFAULT), H5Aclose);
        H5Aread(a, H5T_NATIVE_INT, &type);
    }
    if (type < 0 || type > int(Archive::Type::text)) { ctx->err = std::string("bad type of entry ") + name; return -1; }
    const auto t = Archive::Type(type);
    H space(H5Dget_space(d), H5Sclose);
    hsize_t dims[2] = {0, 1};
    const int rank = H5Sget_simple_extent_ndims(space);
    H5Sget_simple_extent_dims(space, dims, nullptr);
    const std::size_t rows = dims[0], cols = rank == 2 ? dims[1] : 1;
    if (rank < 1 || rank > 2 || (cols && rows > ctx->file_bytes / cols / Archive::type_size(t))) {
        ctx->err = std::string("entry ") + name + " claims more data than the file holds (the file is damaged)";
        return -1;
    }
    std::vector<unsigned char> bytes(rows * cols * Archive::type_size(t));
    if (!bytes.empty() && H5Dread(d, mem_type(t), H5S_ALL, H5S_ALL, H5P_DEFAULT, bytes.data()) < 0) {
        ctx->err = std::string("cannot read entry ") + name;
        return -1;
    }
    if (H5Aexists(d, "fnv1a") > 0) {  // (checkpoints written before session 8 have none)
        unsigned long long want = 0;
        H a(H5Aopen(d, "fnv1a", H5P_DEFAULT), H5Aclose);
        if (H5Aread(a, H5T_NATIVE_ULLONG, &want) < 0 || want != fnv1a(bytes.data(), bytes.size())) {
            ctx->err = std::string("entry ") + name + " is corrupted (its checksum differs)";
            return -1;
        }
    }
    ctx->ar->put_raw(name, t, rows, cols, bytes.data());
    return 0;
}
}  // namespace

bool read_checkpoint(const fs::path& path, Archive& ar, std::string& err) {
    quiet();
    if (!fs::exists(path)) { err = "no checkpoint at " + path.string(); return false; }
    if (const std::string bad = check_seal(path); !bad.empty()) {
        err = path.string() + " cannot be used: " + bad;
        return false;
    }
    H f(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
    if (!f.ok()) { err = path.string() + " is not a readable HDF5 file"; return false; }
    std::string format;
    double complete = 0;
    if (!read_attr_string(f, "format", format) || format != "hopperdem-checkpoint") {
        err = path.string() + " is not a hopperdem checkpoint";
        return false;
    }
    if (!read_attr_double(f, "complete", complete) || complete != 1) { err = path.string() + " is incomplete"; return false; }
    std::error_code ec;
    VisitCtx ctx{&ar, {}, fs::file_size(path, ec)};
    if (H5Ovisit(f, H5_INDEX_NAME, H5_ITER_INC, visit_entry, &ctx) < 0) {
        err = path.string() + ": " + (ctx.err.empty() ? "cannot read" : ctx.err);
        return false;
    }
    return true;
}

// ---- the run file ---------------------------------------------------------------------------

RunFile::~RunFile() { close(); }

void RunFile::close() {
    if (file_ >= 0) {
        H5Fflush(hid_t(file_), H5F_SCOPE_GLOBAL);
        H5Fclose(hid_t(file_));
        file_ = -1;
        std::string err;
        if (user_block_) seal_file(path_, kRunTag, err);  // (unsealed, the file is still read: as a killed run's)
    }
    file_ = -1;
}

bool RunFile::create(const fs::path& path, const RunMeta& meta, std::string& err) {
    quiet();
    close();
    path_ = path;
    index_.clear();
    H fcpl(H5Pcreate(H5P_FILE_CREATE), H5Pclose);
    H5Pset_userblock(fcpl, kUserBlock);
    const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, fcpl, H5P_DEFAULT);
    if (f < 0) { err = "cannot create " + path.string(); return false; }
    file_ = f;
    user_block_ = true;
    H5Fflush(f, H5F_SCOPE_GLOBAL);
    if (!write_block_tag(path, kRunOpenTag, err)) return false;  // sealed by close()
    attr_string(f, "format", "hopperdem-run");
    attr_num<int>(f, "format_version", 1, H5T_NATIVE_INT);
    attr_string(f, "scene_name", meta.scene_name);
    attr_string(f, "scene_file", meta.scene_file);
    attr_num<int>(f, "threads", meta.threads, H5T_NATIVE_INT);
    attr_num<double>(f, "dt_s", meta.dt, H5T_NATIVE_DOUBLE);
    std::string sets;
    for (const auto& s : meta.overrides) sets += s + "\n";
    bool ok = write_string_dataset(f, "/scene/text", meta.scene_text) && write_string_dataset(f, "/scene/overrides", sets);
    {
        H g(H5Gcreate2(f, "/snapshots", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
        ok = ok && g.ok();
        for (const auto* fd : snapshot_fields()) {
            attr_string(g, (std::string(fd->name) + "_unit").c_str(), std::string(fd->unit));
        }
    }
    if (!meta.psd.empty()) ok = ok && write_attributes("/psd", meta.psd, err);
    if (!meta.hopper.empty()) ok = ok && write_attributes("/hopper", meta.hopper, err);
    if (!ok) { err = "cannot write the metadata of " + path.string(); return false; }
    H5Fflush(f, H5F_SCOPE_GLOBAL);
    return true;
}

bool RunFile::reopen(const fs::path& path, double after_time, std::string& err) {
    quiet();
    close();
    path_ = path;
    std::string why;
    const Seal seal = read_seal(path, kRunTag, why);
    if (seal == Seal::damaged) { err = path.string() + " cannot be continued: " + why; return false; }
    if (seal != Seal::sealed) {
        if (const std::string bad = RunReader::probe(path); !bad.empty()) {
            err = path.string() + " cannot be continued: " + bad;
            return false;
        }
    }
    if (seal == Seal::sealed && !write_block_tag(path, kRunOpenTag, err)) return false;  // open again until close()
    user_block_ = seal != Seal::legacy;
    const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    if (f < 0) { err = path.string() + " cannot be opened (cut short by a kill?)"; return false; }
    file_ = f;
    std::string bad;
    auto all = read_index(f, bad);
    if (!bad.empty()) {
        user_block_ = false;  // (a damaged file is never sealed)
        close();
        err = path.string() + " cannot be continued: the attributes of " + bad + " are damaged";
        return false;
    }
    index_.clear();
    for (const auto& s : all) {
        if (s.time > after_time) H5Ldelete(f, s.group.c_str(), H5P_DEFAULT);
        else index_.push_back(s);
    }
    return true;
}

bool RunFile::write_snapshot(const SnapshotFrame& fr, std::string& err) {
    quiet();
    if (file_ < 0) { err = "the run file is not open"; return false; }
    const hid_t f = hid_t(file_);
    const std::string gname = group_name(fr.index);
    if (H5Lexists(f, gname.c_str(), H5P_DEFAULT) > 0) H5Ldelete(f, gname.c_str(), H5P_DEFAULT);
    H g(H5Gcreate2(f, gname.c_str(), lcpl_intermediate(), H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    if (!g.ok()) { err = "cannot create " + gname + " in " + path_.string(); return false; }
    attr_num<double>(g, "time_s", fr.time, H5T_NATIVE_DOUBLE);
    attr_num<double>(g, "index", double(fr.index), H5T_NATIVE_DOUBLE);
    attr_num<double>(g, "step", double(fr.step), H5T_NATIVE_DOUBLE);
    attr_num<double>(g, "time_since_open_s", fr.time_since_open, H5T_NATIVE_DOUBLE);
    attr_num<double>(g, "discharged_mass_kg", fr.discharged_mass, H5T_NATIVE_DOUBLE);
    attr_num<double>(g, "count", double(fr.count), H5T_NATIVE_DOUBLE);
    attr_string(g, "phase", fr.phase);
    for (const auto& c : fr.columns) {
        const std::string n(c.field->name);
        const bool ok = c.field->store == FieldStore::u32
                            ? write_array_summed(g, n, H5T_NATIVE_UINT32, H5T_STD_U32LE, fr.count, 1, c.ids.data(),
                                                 c.ids.size() * sizeof(std::uint32_t))
                            : write_array_summed(g, n, H5T_NATIVE_FLOAT, H5T_IEEE_F32LE, fr.count,
                                                 std::size_t(c.field->components), c.values.data(), c.values.size() * sizeof(float));
        if (!ok) { err = "cannot write " + gname + "/" + n + " in " + path_.string(); return false; }
        H d(H5Dopen2(g, n.c_str(), H5P_DEFAULT), H5Dclose);
        attr_string(d, "unit", std::string(c.field->unit));
    }
    SnapshotInfo s;
    s.group = gname; s.index = fr.index; s.time = fr.time; s.step = fr.step; s.phase = fr.phase;
    s.time_since_open = fr.time_since_open; s.discharged_mass = fr.discharged_mass; s.count = fr.count;
    attr_num<unsigned long long>(g, "meta_fnv1a", snapshot_meta_hash(s), H5T_NATIVE_ULLONG);
    H5Fflush(f, H5F_SCOPE_GLOBAL);
    index_.push_back(s);
    return true;
}

bool RunFile::write_table(const std::string& group, const std::vector<std::pair<std::string, std::vector<double>>>& cols,
                          std::string& err) {
    quiet();
    if (file_ < 0) { err = "the run file is not open"; return false; }
    const hid_t f = hid_t(file_);
    for (const auto& [name, v] : cols)
        if (!write_array_summed(f, group + "/" + name, H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE, v.size(), 1, v.data(),
                                v.size() * sizeof(double))) {
            err = "cannot write " + group + "/" + name + " in " + path_.string();
            return false;
        }
    H5Fflush(f, H5F_SCOPE_GLOBAL);
    return true;
}

bool RunFile::write_attributes(const std::string& group, const std::map<std::string, double>& attrs, std::string& err) {
    quiet();
    if (file_ < 0) { err = "the run file is not open"; return false; }
    const hid_t f = hid_t(file_);
    if (H5Lexists(f, group.c_str(), H5P_DEFAULT) <= 0) {
        H g(H5Gcreate2(f, group.c_str(), lcpl_intermediate(), H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    }
    H g(H5Gopen2(f, group.c_str(), H5P_DEFAULT), H5Gclose);
    if (!g.ok()) { err = "cannot open " + group + " in " + path_.string(); return false; }
    for (const auto& [k, v] : attrs)
        if (!attr_num<double>(g, k.c_str(), v, H5T_NATIVE_DOUBLE)) { err = "cannot write " + group + "@" + k; return false; }
    std::uint64_t h = 0;
    if (!attributes_hash(g, h) || !attr_num<unsigned long long>(g, "attrs_fnv1a", h, H5T_NATIVE_ULLONG)) {
        err = "cannot write the checksum of " + group;
        return false;
    }
    return true;
}

// ---- reading --------------------------------------------------------------------------------

RunReader::~RunReader() {
    if (file_ >= 0) H5Fclose(hid_t(file_));
}

bool RunReader::open(const fs::path& path, std::string& err) {
    quiet();
    if (!fs::exists(path)) { err = "no run file at " + path.string(); return false; }
    std::string why;
    const Seal seal = read_seal(path, kRunTag, why);
    if (seal == Seal::damaged) { err = path.string() + " cannot be read: " + why; return false; }
    if (seal != Seal::sealed) {
        if (const std::string bad = probe(path); !bad.empty()) { err = path.string() + " cannot be read: " + bad; return false; }
    }
    return open_hdf5(path, err);
}

bool RunReader::open_hdf5(const fs::path& path, std::string& err) {
    std::error_code ec;
    file_bytes_ = fs::file_size(path, ec);
    const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    if (f < 0) { err = path.string() + " is not a readable HDF5 file"; return false; }
    file_ = f;
    std::string format;
    if (!read_attr_string(f, "format", format) || format != "hopperdem-run") {
        err = path.string() + " is not a hopperdem run file";
        return false;
    }
    std::string bad;
    index_ = read_index(f, bad);
    if (!bad.empty()) { err = path.string() + ": the attributes of " + bad + " are damaged"; return false; }
    return true;
}

namespace {
/// A dataset's values, as many as `expect` (or, with expect < 0, no more than a deflated file of
/// `file_bytes` can hold), checked against its checksum where it has one (files written from
/// session 9 on).
bool read_dataset(hid_t file, const std::string& name, hid_t mtype, std::size_t elem, std::vector<unsigned char>& out,
                  std::string& err, std::uintmax_t file_bytes, long long expect = -1) {
    H d(H5Dopen2(file, name.c_str(), H5P_DEFAULT), H5Dclose);
    if (!d.ok()) { err = "no dataset " + name; return false; }
    H space(H5Dget_space(d), H5Sclose);
    const hssize_t n = space.ok() ? H5Sget_simple_extent_npoints(space) : -1;
    const double most = 1100.0 * double(file_bytes) / double(elem);  // deflate's largest ratio is about 1032:1
    if (n < 0 || (expect >= 0 && n != expect) || double(n) > most) {
        err = name + " holds " + std::to_string(n) + " values" +
              (expect >= 0 ? ", its snapshot says " + std::to_string(expect) : std::string(", more than the file can hold")) +
              " (the run file is damaged)";
        return false;
    }
    out.resize(std::size_t(n) * elem);
    if (n > 0 && H5Dread(d, mtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0) { err = "cannot read " + name; return false; }
    if (H5Aexists(d, "fnv1a") > 0) {
        unsigned long long want = 0;
        H a(H5Aopen(d, "fnv1a", H5P_DEFAULT), H5Aclose);
        if (!a.ok() || H5Aread(a, H5T_NATIVE_ULLONG, &want) < 0 || want != fnv1a(out.data(), out.size())) {
            err = name + " is damaged (its checksum differs)";
            return false;
        }
    }
    return true;
}
}  // namespace

std::string RunReader::read_all() const {
    std::string err;
    std::vector<float> v;
    std::vector<std::uint32_t> ids;
    for (const auto& s : index_)
        for (const auto* f : snapshot_fields()) {
            const bool ok = f->store == FieldStore::u32 ? read_ids(s, ids, err) : read(s, std::string(f->name), v, err);
            if (!ok && H5Lexists(hid_t(file_), (s.group + "/" + std::string(f->name)).c_str(), H5P_DEFAULT) > 0) return err;
        }
    for (const char* group : {"/discharge", "/timeseries"}) {
        if (H5Lexists(hid_t(file_), group, H5P_DEFAULT) <= 0) continue;
        H g(H5Gopen2(hid_t(file_), group, H5P_DEFAULT), H5Gclose);
        H5G_info_t info{};
        if (!g.ok() || H5Gget_info(g, &info) < 0) return std::string("cannot read ") + group;
        std::vector<double> col;
        for (hsize_t k = 0; k < info.nlinks; ++k) {
            char buf[128];
            if (H5Lget_name_by_idx(g, ".", H5_INDEX_NAME, H5_ITER_INC, k, buf, sizeof buf, H5P_DEFAULT) <= 0) break;
            if (!read_column(group, buf, col, err)) return err;
        }
    }
    std::string text;
    if (H5Lexists(hid_t(file_), "/scene", H5P_DEFAULT) > 0 && H5Lexists(hid_t(file_), "/scene/text", H5P_DEFAULT) > 0 &&
        !read_text("/scene/text", text, err))
        return err;
    return "";
}

std::string RunReader::probe(const fs::path& path) {
    int fds[2];
    if (::pipe(fds) != 0) return "";  // (no child to be had: read it here)
    const pid_t pid = ::fork();
    if (pid < 0) { ::close(fds[0]); ::close(fds[1]); return ""; }
    if (pid == 0) {
        // The child: its own messages (HDF5's, a sanitizer's about the library) go nowhere;
        // what it found goes up the pipe; it leaves by _exit (no handlers of the parent run).
        ::close(fds[0]);
        const int null = ::open("/dev/null", O_WRONLY);
        if (null >= 0) ::dup2(null, 2);
        quiet();
        // HOPPER_FAULT_PROBE=crash|hang: the library's failures, injected (the tests of this path).
        if (const char* f = std::getenv("HOPPER_FAULT_PROBE")) {
            if (std::strcmp(f, "crash") == 0) ::raise(SIGSEGV);
            if (std::strcmp(f, "hang") == 0) for (;;) ::pause();
        }
        std::string why;
        {
            RunReader rd;
            if (!rd.open_hdf5(path, why)) why = why.empty() ? "not readable" : why;
            else why = rd.read_all();
        }
        if (!why.empty() && ::write(fds[1], why.data(), std::min<std::size_t>(why.size(), 4000)) < 0) why = "x";
        ::_exit(why.empty() ? 0 : 1);
    }
    ::close(fds[1]);
    // A damaged count can also make the library loop: the child gets a minute and one more per
    // 100 MB of file.
    std::error_code ec;
    double limit = 60.0 + double(fs::file_size(path, ec)) / 1e8;
    if (const char* l = std::getenv("HOPPER_PROBE_LIMIT_S")) limit = std::max(0.1, std::atof(l));
    int status = 0;
    bool timed_out = false;
    for (double waited = 0;; waited += 0.005) {
        const pid_t r = ::waitpid(pid, &status, WNOHANG);
        if (r == pid) break;
        if (r < 0) return "";
        if (waited > limit) { ::kill(pid, SIGKILL); ::waitpid(pid, &status, 0); timed_out = true; break; }
        ::usleep(5000);
    }
    char buf[4001] = {};
    const ssize_t n = ::read(fds[0], buf, 4000);
    ::close(fds[0]);
    if (timed_out) return "reading it did not end within " + std::to_string(int(limit)) + " s (the file is damaged)";
    if (WIFSIGNALED(status))
        return "the HDF5 library failed on it (signal " + std::to_string(WTERMSIG(status)) + "): the file is damaged";
    if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return "";
    return n > 0 ? std::string(buf, std::size_t(n)) : std::string("it is damaged");
}

bool RunReader::read(const SnapshotInfo& s, const std::string& field, std::vector<float>& out, std::string& err) const {
    std::vector<unsigned char> b;
    const ParticleField* fd = find_field(field);
    const long long expect = fd ? (long long)(s.count * std::size_t(fd->components)) : -1;
    if (!read_dataset(hid_t(file_), s.group + "/" + field, H5T_NATIVE_FLOAT, sizeof(float), b, err, file_bytes_, expect))
        return false;
    out.resize(b.size() / sizeof(float));
    std::memcpy(out.data(), b.data(), b.size());
    return true;
}

bool RunReader::read_ids(const SnapshotInfo& s, std::vector<std::uint32_t>& out, std::string& err) const {
    std::vector<unsigned char> b;
    if (!read_dataset(hid_t(file_), s.group + "/id", H5T_NATIVE_UINT32, 4, b, err, file_bytes_, (long long)s.count)) return false;
    out.resize(b.size() / 4);
    std::memcpy(out.data(), b.data(), b.size());
    return true;
}

bool RunReader::read_column(const std::string& group, const std::string& name, std::vector<double>& out,
                            std::string& err) const {
    std::vector<unsigned char> b;
    if (!read_dataset(hid_t(file_), group + "/" + name, H5T_NATIVE_DOUBLE, 8, b, err, file_bytes_)) return false;
    out.resize(b.size() / 8);
    std::memcpy(out.data(), b.data(), b.size());
    return true;
}

bool RunReader::read_text(const std::string& dataset, std::string& out, std::string& err) const {
    H d(H5Dopen2(hid_t(file_), dataset.c_str(), H5P_DEFAULT), H5Dclose);
    if (!d.ok()) { err = "no dataset " + dataset; return false; }
    H type(H5Dget_type(d), H5Tclose);
    const std::size_t n = H5Tget_size(type);
    if (!type.ok() || H5Tget_class(type) != H5T_STRING || H5Tis_variable_str(type) > 0 || n > file_bytes_) {
        err = dataset + " is not a text the file can hold (the run file is damaged)";
        return false;
    }
    std::string s(n, '\0');
    if (H5Dread(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, s.data()) < 0) { err = "cannot read " + dataset; return false; }
    while (!s.empty() && s.back() == '\0') s.pop_back();
    out = s;
    return true;
}

bool RunReader::read_attribute(const std::string& object, const std::string& name, double& out) const {
    H o(H5Oopen(hid_t(file_), object.c_str(), H5P_DEFAULT), H5Oclose);
    if (!o.ok() || !read_attr_double(o, name.c_str(), out)) return false;
    if (H5Aexists(o, "attrs_fnv1a") > 0) {  // a damaged value is not read
        std::uint64_t h = 0;
        unsigned long long w = 0;
        H a(H5Aopen(o, "attrs_fnv1a", H5P_DEFAULT), H5Aclose);
        if (!a.ok() || H5Aread(a, H5T_NATIVE_ULLONG, &w) < 0 || !attributes_hash(o, h) || h != w) return false;
    }
    return true;
}

// ---- XDMF -----------------------------------------------------------------------------------

bool write_xdmf(const fs::path& path, const std::string& h5_name, const std::vector<SnapshotInfo>& snaps, std::string& err) {
    std::ostringstream o;
    o.precision(10);
    o << "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"3.0\">\n <Domain>\n"
      << "  <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
    for (const auto& s : snaps) {
        const std::size_t n = s.count;
        if (n == 0) continue;  // an empty hopper: ParaView's Xdmf2 reader fails on empty datasets
        o << "   <Grid Name=\"snapshot_" << s.index << "\" GridType=\"Uniform\">\n"
          << "    <Time Value=\"" << s.time << "\"/>\n"
          << "    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << n << "\" NodesPerElement=\"1\"/>\n";
        for (const auto* f : snapshot_fields()) {
            const bool u = f->store == FieldStore::u32;
            const std::string item = "<DataItem Dimensions=\"" + std::to_string(n) + (f->components == 3 ? " 3" : "") +
                                     "\" NumberType=\"" + (u ? "UInt" : "Float") + "\" Precision=\"4\" Format=\"HDF\">" +
                                     h5_name + ":" + s.group + "/" + std::string(f->name) + "</DataItem>";
            if (f->name == "position") {
                o << "    <Geometry GeometryType=\"XYZ\">" << item << "</Geometry>\n";
            } else {
                o << "    <Attribute Name=\"" << f->name << "\" AttributeType=\"" << (f->components == 3 ? "Vector" : "Scalar")
                  << "\" Center=\"Node\">" << item << "</Attribute>\n";
            }
        }
        o << "   </Grid>\n";
    }
    o << "  </Grid>\n </Domain>\n</Xdmf>\n";
    return write_text_atomic(path, o.str(), err);
}

}  // namespace hopper::io
