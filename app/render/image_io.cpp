#include "render/image_io.h"

#include <png.h>

#include <cerrno>
#include <csetjmp>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <sys/wait.h>

namespace hopperapp {

namespace {

struct FileCloser {
    std::FILE* f;
    ~FileCloser() {
        if (f) std::fclose(f);
    }
};

std::string shell_quote(const std::string& s) {
    std::string q = "'";
    for (char c : s) {
        if (c == '\'') q += "'\\''";
        else q += c;
    }
    return q + "'";
}

// libpng reports errors by longjmp: keep the objects with destructors out of this frame.
bool write_png_stream(std::FILE* f, int width, int height, const std::vector<std::uint8_t>& rgb, int compression) {
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png ? png_create_info_struct(png) : nullptr;
    if (!png || !info) {
        png_destroy_write_struct(&png, &info);
        return false;
    }
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        return false;
    }
    png_init_io(png, f);
    png_set_compression_level(png, compression);
    png_set_IHDR(png, info, png_uint_32(width), png_uint_32(height), 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (int y = 0; y < height; ++y)
        png_write_row(png, rgb.data() + std::size_t(y) * std::size_t(width) * 3);
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    return true;
}

}  // namespace

bool write_png(const std::string& path, int width, int height, const std::vector<std::uint8_t>& rgb, std::string& error,
               int compression) {
    if (width <= 0 || height <= 0 || rgb.size() != std::size_t(width) * std::size_t(height) * 3) {
        error = "write_png: bad image size";
        return false;
    }
    const std::string tmp = path + ".tmp";
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) {
        error = "cannot write " + tmp + ": " + std::strerror(errno);
        return false;
    }
    const bool written = write_png_stream(f, width, height, rgb, compression);
    const bool flushed = std::fflush(f) == 0 && !std::ferror(f);
    const bool closed = std::fclose(f) == 0;
    if (!written || !flushed || !closed) {
        error = "cannot write " + tmp + (written ? ": " + std::string(std::strerror(errno)) : ": libpng failed");
        std::error_code ec;
        std::filesystem::remove(tmp, ec);
        return false;
    }
    std::error_code ec;
    std::filesystem::rename(tmp, path, ec);
    if (ec) {
        error = "cannot rename " + tmp + ": " + ec.message();
        return false;
    }
    return true;
}

bool png_size(const std::string& path, int& width, int& height) {
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return false;
    FileCloser closer{f};
    unsigned char h[24];
    if (std::fread(h, 1, 24, f) != 24) return false;
    static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    if (std::memcmp(h, sig, 8) != 0 || std::memcmp(h + 12, "IHDR", 4) != 0) return false;
    auto be32 = [](const unsigned char* p) { return int((unsigned(p[0]) << 24) | (unsigned(p[1]) << 16) | (unsigned(p[2]) << 8) | p[3]); };
    width = be32(h + 16);
    height = be32(h + 20);
    return true;
}

bool read_png(const std::string& path, int& width, int& height, std::vector<std::uint8_t>& rgb) {
    png_image img;
    std::memset(&img, 0, sizeof img);
    img.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&img, path.c_str())) return false;
    img.format = PNG_FORMAT_RGB;
    rgb.resize(PNG_IMAGE_SIZE(img));
    if (!png_image_finish_read(&img, nullptr, rgb.data(), 0, nullptr)) {
        png_image_free(&img);
        return false;
    }
    width = int(img.width);
    height = int(img.height);
    return true;
}

MovieWriter::~MovieWriter() {
    std::string ignored;
    if (pipe_) close(ignored);
}

bool MovieWriter::open(const std::string& path, int width, int height, double fps, std::string& error) {
    if (width % 2 || height % 2) {
        error = "H.264 (yuv420p) needs an even width and height, not " + std::to_string(width) + "x" + std::to_string(height);
        return false;
    }
    std::signal(SIGPIPE, SIG_IGN);  // a dead ffmpeg makes fwrite fail instead of killing us
    const char* env = std::getenv("HOPPER_FFMPEG");
    const std::string ffmpeg = env && *env ? env : "ffmpeg";
    char fps_txt[32];
    std::snprintf(fps_txt, sizeof fps_txt, "%g", fps);
    const std::string cmd = shell_quote(ffmpeg) + " -y -loglevel error -f rawvideo -pix_fmt rgb24 -s " + std::to_string(width) +
                            "x" + std::to_string(height) + " -r " + fps_txt + " -i - -c:v libx264 -pix_fmt yuv420p " +
                            shell_quote(path);
    pipe_ = popen(cmd.c_str(), "w");
    if (!pipe_) {
        error = "cannot start ffmpeg (" + cmd + "): " + std::strerror(errno);
        return false;
    }
    bytes_ = std::size_t(width) * std::size_t(height) * 3;
    frames_ = 0;
    path_ = path;
    return true;
}

bool MovieWriter::write(const std::vector<std::uint8_t>& rgb, std::string& error) {
    if (!pipe_) {
        error = "the movie is not open";
        return false;
    }
    if (rgb.size() != bytes_) {
        error = "movie frame of the wrong size";
        return false;
    }
    if (std::fwrite(rgb.data(), 1, rgb.size(), pipe_) != rgb.size()) {
        error = "ffmpeg stopped taking frames for " + path_ + " (is ffmpeg installed, with libx264?)";
        return false;
    }
    ++frames_;
    return true;
}

bool MovieWriter::close(std::string& error) {
    if (!pipe_) return true;
    const int status = pclose(pipe_);
    pipe_ = nullptr;
    if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        error = "ffmpeg failed writing " + path_ + " (exit status " +
                std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ")";
        return false;
    }
    return true;
}

}  // namespace hopperapp
