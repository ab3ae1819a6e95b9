// The run file (run.h5, docs/output-format.md): written by RunFile on the writer thread, read by
// RunReader (the analysis, the tests), and its XDMF sidecar.
#include "hopper/io/h5.h"

#include "h5_common.h"
#include "hopper/hash.h"
#include "hopper/io/files.h"

#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <iomanip>
#include <sstream>
#include <sys/wait.h>
#include <unistd.h>

namespace hopper::io {

using namespace h5;

namespace {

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
    // Without the file lock (open_read_only): the run that writes this file holds it, and a
    // reader still sees the file as of the run's last flush, e.g. `render --replay` of a long
    // run that is still going. An unsealed file is read whole in a child first (open()), so a
    // write caught half-way is a refusal.
    const hid_t f = open_read_only(path);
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
