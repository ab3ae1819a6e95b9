// Small text files: read whole, byte for byte (the one way a scene file is read: the loader,
// `hopperdem run`'s scene check, the bed cache's keys of run, bench and the GUI all see the same
// bytes), and written atomically: a temporary beside it, then rename, so that a reader (or a
// kill at any moment) sees the old file or the new one, never half of one.
#pragma once

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace hopper::io {

/// The file's bytes into `out`; false (out empty) when it cannot be opened.
inline bool read_text_file(const std::filesystem::path& path, std::string& out) {
    out.clear();
    std::ifstream in(path, std::ios::binary);
    if (!in) return false;
    std::ostringstream ss;
    ss << in.rdbuf();
    out = ss.str();
    return true;
}

/// The file's bytes ("" when it cannot be opened).
inline std::string read_text_file(const std::filesystem::path& path) {
    std::string s;
    read_text_file(path, s);
    return s;
}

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
