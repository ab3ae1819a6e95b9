// Frames out: PNG files (libpng) and an H.264 MP4 through Debian's ffmpeg (raw RGB on a pipe).
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace hopperapp {

/// Writes 8-bit RGB rows top-down as a PNG (written to path + ".tmp", then renamed).
/// Returns false with the reason in `error`.
bool write_png(const std::string& path, int width, int height, const std::vector<std::uint8_t>& rgb,
               std::string& error, int compression = 6);

/// Reads a PNG's size from its header (tests and checks). Returns false if it is not a PNG.
bool png_size(const std::string& path, int& width, int& height);

/// Reads a PNG into 8-bit RGB rows top-down (tests). Returns false on failure.
bool read_png(const std::string& path, int& width, int& height, std::vector<std::uint8_t>& rgb);

/// ffmpeg -f rawvideo -pix_fmt rgb24 -s WxH -r F -i - -c:v libx264 -pix_fmt yuv420p FILE.
class MovieWriter {
public:
    MovieWriter() = default;
    ~MovieWriter();
    MovieWriter(const MovieWriter&) = delete;
    MovieWriter& operator=(const MovieWriter&) = delete;

    /// Starts ffmpeg (`ffmpeg` on PATH, or $HOPPER_FFMPEG). Width and height must be even.
    bool open(const std::string& path, int width, int height, double fps, std::string& error);
    /// One frame of rows top-down.
    bool write(const std::vector<std::uint8_t>& rgb, std::string& error);
    /// Closes the pipe and waits for ffmpeg; false if it failed.
    bool close(std::string& error);
    bool is_open() const { return pipe_ != nullptr; }
    std::size_t frames() const { return frames_; }

private:
    std::FILE* pipe_ = nullptr;
    std::size_t bytes_ = 0, frames_ = 0;
    std::string path_;
};

}  // namespace hopperapp
