// HDF5 files (C API, libhdf5 1.10): the run file run.h5 (docs/output-format.md: the scene,
// the PSD, the time series and the particle snapshots, chunked and deflate-compressed), its
// XDMF sidecar for ParaView, and checkpoints (an Archive, one dataset per entry, written
// atomically). Not thread-safe: one thread at a time uses these (the run's writer thread).
#pragma once

#include "hopper/archive.h"
#include "hopper/io/frame.h"

#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace hopper::io {

namespace fs = std::filesystem;

/// Writes the archive to `path` atomically: a temporary file beside it, fsync, rename, fsync of
/// the directory. A kill at any moment leaves either the old file or the new one.
bool write_checkpoint(const Archive& ar, const fs::path& path, std::string& err);
/// Reads a checkpoint written by write_checkpoint.
bool read_checkpoint(const fs::path& path, Archive& ar, std::string& err);

/// What a snapshot group of the run file holds, besides its datasets.
struct SnapshotInfo {
    std::string group;            ///< "/snapshots/000012"
    std::size_t index = 0;
    double time = 0;              ///< (unit: s)
    std::uint64_t step = 0;
    std::string phase;
    double time_since_open = 0;   ///< (unit: s)
    double discharged_mass = 0;   ///< (unit: kg)
    std::size_t count = 0;
};

/// Metadata of a run, written when the run file is created.
struct RunMeta {
    std::string scene_name;
    std::string scene_file;
    std::string scene_text;               ///< the scene file as read
    std::vector<std::string> overrides;   ///< the --set assignments
    std::map<std::string, double> psd;    ///< the set PSD (mean_m, sigma_over_mu, d_min_m, d_max_m); empty for plain scenes
    std::map<std::string, double> hopper; ///< the geometry (cone_height_m, cylinder_diameter_m, ...); empty for plain scenes
    int threads = 1;
    double dt = 0;                        ///< (unit: s)
};

/// The run file, open for writing.
class RunFile {
public:
    RunFile() = default;
    ~RunFile();
    RunFile(const RunFile&) = delete;
    RunFile& operator=(const RunFile&) = delete;

    /// Creates (truncates) the file and writes the metadata. Until close() seals it, its user
    /// block says "hopperdem-run open" (docs/output-format.md).
    bool create(const fs::path& path, const RunMeta& meta, std::string& err);
    /// Opens an existing run file to continue it (resume): snapshots later than `after_time` are
    /// removed (the resumed run writes them again). False if it cannot be opened or is damaged
    /// (its seal, or, unsealed, a read of the whole of it: RunReader::open).
    bool reopen(const fs::path& path, double after_time, std::string& err);
    /// Appends one snapshot group (chunked, shuffle + deflate) and flushes the file.
    bool write_snapshot(const SnapshotFrame& f, std::string& err);
    /// A table of columns under `group` (e.g. "/timeseries"), replacing an older one.
    bool write_table(const std::string& group, const std::vector<std::pair<std::string, std::vector<double>>>& cols,
                     std::string& err);
    /// Numbers as attributes of `group` (created if needed), e.g. the filled PSD's statistics.
    bool write_attributes(const std::string& group, const std::map<std::string, double>& attrs, std::string& err);
    void close();
    bool is_open() const { return file_ >= 0; }
    const std::vector<SnapshotInfo>& snapshots() const { return index_; }
    const fs::path& path() const { return path_; }

private:
    std::int64_t file_ = -1;  // an hid_t
    fs::path path_;
    bool user_block_ = false;  ///< sealed by close() (run files of the format's first versions have none)
    std::vector<SnapshotInfo> index_;
};

/// Reading a run file (analysis, tests).
class RunReader {
public:
    RunReader() = default;
    ~RunReader();
    RunReader(const RunReader&) = delete;
    RunReader& operator=(const RunReader&) = delete;
    /// Opens a run file. A sealed file (closed by its run: the whole-file checksum in its user
    /// block) is checked before HDF5 parses it; an unsealed one (a run still writing it, or
    /// killed) is first read whole in a child process (HDF5 1.10 can crash on damaged metadata:
    /// a crash there becomes this refusal). False with the reason when damaged.
    bool open(const fs::path& path, std::string& err);
    const std::vector<SnapshotInfo>& snapshots() const { return index_; }
    /// A float field of a snapshot (count * components values).
    bool read(const SnapshotInfo& s, const std::string& field, std::vector<float>& out, std::string& err) const;
    bool read_ids(const SnapshotInfo& s, std::vector<std::uint32_t>& out, std::string& err) const;
    /// A column of a table ("/discharge", "mass_kg").
    bool read_column(const std::string& group, const std::string& name, std::vector<double>& out, std::string& err) const;
    bool read_text(const std::string& dataset, std::string& out, std::string& err) const;
    /// A numeric attribute of a group or dataset.
    bool read_attribute(const std::string& object, const std::string& name, double& out) const;

    /// Reads an unsealed run file whole in a child process: "" or why it cannot be read.
    static std::string probe(const fs::path& path);

private:
    bool open_hdf5(const fs::path& path, std::string& err);
    /// Every snapshot's datasets and every table column, their extents and checksums checked.
    std::string read_all() const;
    std::int64_t file_ = -1;  // an hid_t
    std::uintmax_t file_bytes_ = 0;
    std::vector<SnapshotInfo> index_;
};

/// Writes the XDMF 3 sidecar: a temporal collection of the snapshots as Polyvertex point sets,
/// each field an attribute read from the run file (named relative to the sidecar). Snapshots
/// of no particles are left out (ParaView's Xdmf2 reader fails on empty datasets). Atomic.
bool write_xdmf(const fs::path& path, const std::string& h5_name, const std::vector<SnapshotInfo>& snaps,
                std::string& err);

}  // namespace hopper::io
