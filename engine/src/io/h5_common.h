// Private to engine/src/io: the HDF5 helpers shared by the checkpoint file
// (checkpoint_file.cpp) and the run file (run_file.cpp): scoped handles, attributes, datasets
// with their checksums, and the whole-file seal in a 512-byte user block.
#pragma once

#include <hdf5.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <istream>
#include <string>

namespace hopper::io::h5 {

namespace fs = std::filesystem;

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

/// Silences HDF5's own error printing (we report errors ourselves), once per thread.
void quiet();
/// A link-creation property list that creates intermediate groups.
hid_t lcpl_intermediate();
/// Opens a file read-only without HDF5's file lock (every reader of the engine opens files this
/// way: the same process may not open one file with two locking settings): a run that is still
/// writing its run file holds the lock, and a reader sees the file as of the run's last flush.
/// Negative on failure.
hid_t open_read_only(const fs::path& path);

bool attr_string(hid_t obj, const char* name, const std::string& value);
template <class T>
bool attr_num(hid_t obj, const char* name, T value, hid_t type) {
    H space(H5Screate(H5S_SCALAR), H5Sclose);
    if (H5Aexists(obj, name) > 0) H5Adelete(obj, name);
    H a(H5Acreate2(obj, name, type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    return a.ok() && H5Awrite(a, type, &value) >= 0;
}
bool read_attr_double(hid_t obj, const char* name, double& out);
bool read_attr_string(hid_t obj, const char* name, std::string& out);
/// A string dataset (fixed length, UTF-8), readable by h5py as bytes.
bool write_string_dataset(hid_t loc, const std::string& name, const std::string& value);
/// A numeric dataset of rows x cols; chunked and compressed when `compress` and not empty.
bool write_array(hid_t loc, const std::string& name, hid_t mtype, hid_t ftype, std::size_t rows, std::size_t cols,
                 const void* data, bool compress);
/// write_array (compressed) and the checksum of the data as stored (FNV-1a of `bytes`: the
/// memory type is the file's, little-endian), attribute `fnv1a`.
bool write_array_summed(hid_t loc, const std::string& name, hid_t mtype, hid_t ftype, std::size_t rows,
                        std::size_t cols, const void* data, std::size_t bytes);
bool fsync_path(const fs::path& p, bool dir);

// The whole file's checksum, in a 512-byte user block in front of the HDF5 data (which the
// library skips): "<tag>fnv1a XXXXXXXXXXXXXXXX\n" over every byte after it. A damaged file is
// refused before HDF5 parses it: the library's own reader can fail on damaged object headers
// (a use-after-free in H5Aexists found by the fuzzer under ASan) or loop on a damaged count.
inline constexpr std::size_t kUserBlock = 512;
inline constexpr char kCheckpointTag[] = "hopperdem-checkpoint fnv1a ";
inline constexpr char kRunTag[] = "hopperdem-run fnv1a ";
/// A run file being written (or left by a kill): parsed, its datasets' checksums checked.
inline constexpr char kRunOpenTag[] = "hopperdem-run open\n";

/// FNV-1a of every byte after the user block.
std::uint64_t hash_after_block(std::istream& in);
/// Overwrites the first 64 bytes of the user block with `tag` (zero-padded).
bool write_block_tag(const fs::path& f, const std::string& tag, std::string& err);
/// Writes "<tag>XXXXXXXXXXXXXXXX\n", the checksum of the closed file, into its user block.
bool seal_file(const fs::path& f, const char* tag, std::string& err);

enum class Seal { legacy, open, sealed, damaged };
/// What a file's user block says: legacy (no user block: written before the seals; a
/// checkpoint without one is taken as it is), open (a run file being written), sealed (the
/// checksum holds), damaged (`why` says how).
Seal read_seal(const fs::path& f, const char* tag, std::string& why);

}  // namespace hopper::io::h5
