// Settled beds, cached: a hopper run's state at the moment its bed settled, kept as a checkpoint
// keyed by what shaped the fill (the scene text, the overrides, the thread count), so that a run,
// a bench or a GUI refill of a bed filled before loads it instead of filling again, and a study
// discharges one bed under several settings (docs/output-format.md, "Settled beds").
#pragma once

#include "hopper/archive.h"

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace hopper::io {

namespace fs = std::filesystem;

/// Whether an override changes the settled bed: all do but output.*, discharge.* and the keys
/// starting with one of `ignore` (e.g. "simulation.skin": how fast, not what, is computed).
bool shapes_bed(const std::string& set, const std::vector<std::string>& ignore = {});

/// The key text of a scene's settled bed: the scene file's text, the overrides that shape it
/// (in the order given) and the engine thread count (the bits of a fill depend on it; < 0: left
/// out, for `hopperdem bench`, which compares thread counts on one bed).
std::string bed_key(const std::string& scene_text, const std::vector<std::string>& sets, int threads,
                    const std::vector<std::string>& ignore = {});

/// Archive entries of a settled bed besides the run's own (Run::save): "bed/key", "bed/scene".
void tag_bed(Archive& ar, const std::string& key, const std::string& scene_name);

/// A directory of settled beds with a size bound: the least recently used beds are removed
/// when a new one would take it past the bound.
class BedCache {
public:
    /// $HOPPERDEM_BED_CACHE, else runs/bed-cache (relative to the working directory).
    static fs::path default_dir();
    /// $HOPPERDEM_BED_CACHE_MAX_MB (mebibytes), else 4096 MiB.
    static std::uintmax_t default_max_bytes();

    explicit BedCache(fs::path dir = default_dir(), std::uintmax_t max_bytes = default_max_bytes())
        : dir_(std::move(dir)), max_bytes_(max_bytes) {}

    const fs::path& dir() const { return dir_; }
    std::uintmax_t max_bytes() const { return max_bytes_; }
    /// The file of a key: DIR/<stem>-<hash>.h5 (stem: the scene file's name).
    fs::path file_for(const std::string& stem, const std::string& key) const;
    /// Reads the bed of `key` into ar. False (why says why; empty when there is none) if absent,
    /// unreadable, or stored under another key (a hash collision). A hit marks it recently used.
    bool find(const std::string& stem, const std::string& key, Archive& ar, std::string& why) const;
    /// Writes the bed (tagged with key) atomically, then removes the least recently used others
    /// until the directory fits the bound. False with err on a write error (nothing is lost:
    /// the cache is only a shortcut).
    bool store(const std::string& stem, const std::string& key, const std::string& scene_name, Archive ar,
               std::string& err) const;

    struct Entry {
        fs::path file;
        std::uintmax_t bytes = 0;
        fs::file_time_type used;
    };
    /// The cached beds, most recently used first.
    std::vector<Entry> list() const;
    /// Removes every cached bed (only files this cache wrote: *.h5 and *.h5.tmp). Returns the
    /// number removed.
    std::size_t clear() const;

private:
    fs::path dir_;
    std::uintmax_t max_bytes_;
};

}  // namespace hopper::io
