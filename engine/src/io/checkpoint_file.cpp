// Checkpoints (hopper/io/h5.h): every archive entry a dataset with its type, rows and checksum,
// written to a temporary, sealed, fsynced and renamed into place.
#include "hopper/io/h5.h"

#include "h5_common.h"
#include "hopper/hash.h"

#include <hdf5.h>

#include <cstring>
#include <fstream>

namespace hopper::io {

using namespace h5;

namespace {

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
    H f(open_read_only(path), H5Fclose);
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

}  // namespace hopper::io
