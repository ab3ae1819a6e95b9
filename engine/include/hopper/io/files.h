// Writing a small file atomically: a temporary beside it, then rename, so that a reader (or a
// kill at any moment) sees the old file or the new one, never half of one.
#pragma once

#include <filesystem>
#include <fstream>
#include <string>

namespace hopper::io {

inline bool write_text_atomic(const std::filesystem::path& path, const std::string& text, std::string& err) {
    const std::filesystem::path tmp = path.string() + ".tmp";
    {
        std::ofstream o(tmp, std::ios::binary);
        if (!o) { err = "cannot write " + tmp.string(); return false; }
        o << text;
        if (!o) { err = "write failed: " + tmp.string(); return false; }
    }
    std::error_code ec;
    std::filesystem::rename(tmp, path, ec);
    if (ec) { err = "cannot rename " + tmp.string() + ": " + ec.message(); return false; }
    return true;
}

}  // namespace hopper::io
