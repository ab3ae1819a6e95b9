#include "hopper/io/beds.h"

#include "hopper/hash.h"
#include "hopper/io/h5.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>

namespace hopper::io {

bool shapes_bed(const std::string& set, const std::vector<std::string>& ignore) {
    const std::string key = set.substr(0, set.find('='));
    if (key.rfind("output.", 0) == 0 || key.rfind("discharge.", 0) == 0) return false;
    for (const auto& p : ignore)
        if (key.rfind(p, 0) == 0) return false;
    return true;
}

std::string bed_key(const std::string& scene_text, const std::vector<std::string>& sets, int threads,
                    const std::vector<std::string>& ignore) {
    std::string k = scene_text;
    for (const auto& s : sets)
        if (shapes_bed(s, ignore)) k += "\n--set " + s;
    if (threads >= 0) k += "\n--threads " + std::to_string(threads);
    return k;
}

void tag_bed(Archive& ar, const std::string& key, const std::string& scene_name) {
    ar.put_text("bed/key", key);
    ar.put_text("bed/scene", scene_name);
}

fs::path BedCache::default_dir() {
    const char* d = std::getenv("HOPPERDEM_BED_CACHE");
    return d && *d ? fs::path(d) : fs::path("runs/bed-cache");
}

std::uintmax_t BedCache::default_max_bytes() {
    const char* m = std::getenv("HOPPERDEM_BED_CACHE_MAX_MB");
    const double mb = m && *m ? std::atof(m) : 4096.0;
    return std::uintmax_t(std::max(0.0, mb) * 1048576.0);
}

fs::path BedCache::file_for(const std::string& stem, const std::string& key) const {
    char h[24];
    std::snprintf(h, sizeof h, "-%016llx.h5", (unsigned long long)hopper::fnv1a(key));
    return dir_ / (stem + h);
}

bool BedCache::find(const std::string& stem, const std::string& key, Archive& ar, std::string& why) const {
    why.clear();
    const fs::path f = file_for(stem, key);
    std::error_code ec;
    if (!fs::exists(f, ec)) return false;
    Archive a;
    std::string err, stored;
    if (!read_checkpoint(f, a, err)) { why = f.string() + " cannot be read (" + err + ")"; return false; }
    if (!a.get_text("bed/key", stored) || stored != key) {
        why = f.string() + " holds the bed of another scene (its key differs)";
        return false;
    }
    fs::last_write_time(f, fs::file_time_type::clock::now(), ec);  // recently used
    ar = std::move(a);
    return true;
}

std::vector<BedCache::Entry> BedCache::list() const {
    std::vector<Entry> out;
    std::error_code ec;
    if (!fs::is_directory(dir_, ec)) return out;
    for (const auto& e : fs::directory_iterator(dir_, ec)) {
        if (!e.is_regular_file() || e.path().extension() != ".h5") continue;
        out.push_back({e.path(), e.file_size(ec), e.last_write_time(ec)});
    }
    std::sort(out.begin(), out.end(), [](const Entry& a, const Entry& b) { return a.used > b.used; });
    return out;
}

bool BedCache::store(const std::string& stem, const std::string& key, const std::string& scene_name, Archive ar,
                     std::string& err) const {
    std::error_code ec;
    fs::create_directories(dir_, ec);
    tag_bed(ar, key, scene_name);
    const fs::path f = file_for(stem, key);
    if (!write_checkpoint(ar, f, err)) return false;
    // The bound: the least recently used beds go first; the new one stays even if alone it is larger.
    auto beds = list();
    std::uintmax_t total = 0;
    for (const auto& b : beds) total += b.bytes;
    for (auto it = beds.rbegin(); it != beds.rend() && total > max_bytes_; ++it) {
        if (it->file == f) continue;
        total -= it->bytes;
        fs::remove(it->file, ec);
    }
    return true;
}

std::size_t BedCache::clear() const {
    std::size_t n = 0;
    std::error_code ec;
    if (!fs::is_directory(dir_, ec)) return 0;
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir_, ec)) {
        const std::string name = e.path().filename().string();
        const bool ours = e.path().extension() == ".h5" ||
                          (name.size() > 7 && name.compare(name.size() - 7, 7, ".h5.tmp") == 0);
        if (e.is_regular_file() && ours) files.push_back(e.path());
    }
    for (const auto& f : files) n += fs::remove(f, ec) ? 1 : 0;
    return n;
}

}  // namespace hopper::io
