#include "cache_command.h"

#include "hopper/archive.h"
#include "hopper/io/beds.h"
#include "hopper/io/h5.h"

#include <chrono>
#include <cstdio>
#include <ctime>

namespace hopperapp {

int cache_command(const std::string& action, const std::string& dir) {
    const hopper::io::BedCache cache{std::filesystem::path(dir)};
    if (action == "clear") {
        const std::size_t n = cache.clear();
        std::printf("removed %zu cached bed%s from %s\n", n, n == 1 ? "" : "s", dir.c_str());
        return 0;
    }
    const auto beds = cache.list();
    std::uintmax_t total = 0;
    std::printf("%-44s %10s  %-19s  %s\n", "bed", "MiB", "last used", "scene");
    for (const auto& b : beds) {
        total += b.bytes;
        const auto sys = std::chrono::time_point_cast<std::chrono::system_clock::duration>(
            b.used - std::filesystem::file_time_type::clock::now() + std::chrono::system_clock::now());
        const std::time_t tt = std::chrono::system_clock::to_time_t(sys);
        char when[32];
        std::strftime(when, sizeof when, "%Y-%m-%d %H:%M:%S", std::localtime(&tt));
        hopper::Archive ar;
        std::string err, scene = "?";
        if (hopper::io::read_checkpoint(b.file, ar, err)) ar.get_text("bed/scene", scene);
        std::printf("%-44s %10.1f  %-19s  %s\n", b.file.filename().c_str(), double(b.bytes) / 1048576.0, when, scene.c_str());
    }
    std::printf("%zu bed%s, %.1f MiB in %s (bound %.0f MiB: $HOPPERDEM_BED_CACHE_MAX_MB; the least recently used go first)\n",
                beds.size(), beds.size() == 1 ? "" : "s", double(total) / 1048576.0, dir.c_str(),
                double(cache.max_bytes()) / 1048576.0);
    return 0;
}

}  // namespace hopperapp
