#include "plot.h"

#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

namespace hopperapp::plot {

namespace {

// 3x5 glyphs, one row a string of 3 characters ('#' set), top row first.
const std::map<char, std::array<const char*, 5>>& font() {
    static const std::map<char, std::array<const char*, 5>> f = {
        {'0', {"###", "#.#", "#.#", "#.#", "###"}}, {'1', {".#.", "##.", ".#.", ".#.", "###"}},
        {'2', {"###", "..#", "###", "#..", "###"}}, {'3', {"###", "..#", ".##", "..#", "###"}},
        {'4', {"#.#", "#.#", "###", "..#", "..#"}}, {'5', {"###", "#..", "###", "..#", "###"}},
        {'6', {"###", "#..", "###", "#.#", "###"}}, {'7', {"###", "..#", ".#.", ".#.", ".#."}},
        {'8', {"###", "#.#", "###", "#.#", "###"}}, {'9', {"###", "#.#", "###", "..#", "###"}},
        {'A', {".#.", "#.#", "###", "#.#", "#.#"}}, {'B', {"##.", "#.#", "##.", "#.#", "##."}},
        {'C', {".##", "#..", "#..", "#..", ".##"}}, {'D', {"##.", "#.#", "#.#", "#.#", "##."}},
        {'E', {"###", "#..", "##.", "#..", "###"}}, {'F', {"###", "#..", "##.", "#..", "#.."}},
        {'G', {".##", "#..", "#.#", "#.#", ".##"}}, {'H', {"#.#", "#.#", "###", "#.#", "#.#"}},
        {'I', {"###", ".#.", ".#.", ".#.", "###"}}, {'J', {"..#", "..#", "..#", "#.#", ".#."}},
        {'K', {"#.#", "#.#", "##.", "#.#", "#.#"}}, {'L', {"#..", "#..", "#..", "#..", "###"}},
        {'M', {"#.#", "###", "###", "#.#", "#.#"}}, {'N', {"##.", "#.#", "#.#", "#.#", "#.#"}},
        {'O', {".#.", "#.#", "#.#", "#.#", ".#."}}, {'P', {"##.", "#.#", "##.", "#..", "#.."}},
        {'Q', {".#.", "#.#", "#.#", "##.", ".##"}}, {'R', {"##.", "#.#", "##.", "#.#", "#.#"}},
        {'S', {".##", "#..", ".#.", "..#", "##."}}, {'T', {"###", ".#.", ".#.", ".#.", ".#."}},
        {'U', {"#.#", "#.#", "#.#", "#.#", "###"}}, {'V', {"#.#", "#.#", "#.#", "#.#", ".#."}},
        {'W', {"#.#", "#.#", "###", "###", "#.#"}}, {'X', {"#.#", "#.#", ".#.", "#.#", "#.#"}},
        {'Y', {"#.#", "#.#", ".#.", ".#.", ".#."}}, {'Z', {"###", "..#", ".#.", "#..", "###"}},
        {'.', {"...", "...", "...", "...", ".#."}}, {'-', {"...", "...", "###", "...", "..."}},
        {'+', {"...", ".#.", "###", ".#.", "..."}}, {'/', {"..#", "..#", ".#.", "#..", "#.."}},
        {'(', {".#.", "#..", "#..", "#..", ".#."}}, {')', {".#.", "..#", "..#", "..#", ".#."}},
        {':', {"...", ".#.", "...", ".#.", "..."}}, {'=', {"...", "###", "...", "###", "..."}},
        {'|', {".#.", ".#.", ".#.", ".#.", ".#."}}, {',', {"...", "...", "...", ".#.", "#.."}},
        {'%', {"#.#", "..#", ".#.", "#..", "#.#"}}, {'^', {".#.", "#.#", "...", "...", "..."}},
        {'_', {"...", "...", "...", "...", "###"}}, {'<', {"..#", ".#.", "#..", ".#.", "..#"}},
        {'>', {"#..", ".#.", "..#", ".#.", "#.."}}, {' ', {"...", "...", "...", "...", "..."}},
    };
    return f;
}

}  // namespace

Rgb colormap(double t) {
    static const double a[5][3] = {{68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};
    t = std::clamp(t, 0.0, 1.0) * 4.0;
    const int k = std::min(3, int(t));
    const double f = t - k;
    Rgb c;
    for (int i = 0; i < 3; ++i) c[std::size_t(i)] = (unsigned char)std::lround(a[k][i] + f * (a[k + 1][i] - a[k][i]));
    return c;
}

Canvas::Canvas(int w, int h) : w_(w), h_(h), rgb_(std::size_t(w) * std::size_t(h) * 3, 255) {}

void Canvas::pixel(int x, int y, Rgb c) {
    if (x < 0 || y < 0 || x >= w_ || y >= h_) return;
    auto* p = &rgb_[(std::size_t(y) * std::size_t(w_) + std::size_t(x)) * 3];
    p[0] = c[0]; p[1] = c[1]; p[2] = c[2];
}

void Canvas::rect(int x0, int y0, int x1, int y1, Rgb c) {
    if (x0 > x1) std::swap(x0, x1);
    if (y0 > y1) std::swap(y0, y1);
    for (int y = std::max(0, y0); y <= std::min(h_ - 1, y1); ++y)
        for (int x = std::max(0, x0); x <= std::min(w_ - 1, x1); ++x) pixel(x, y, c);
}

void Canvas::line(double x0, double y0, double x1, double y1, Rgb c, int thick) {
    const double len = std::max(std::abs(x1 - x0), std::abs(y1 - y0));
    const int n = std::max(1, int(std::ceil(len)));
    const int h = thick / 2;
    for (int k = 0; k <= n; ++k) {
        const double t = double(k) / n;
        const int x = int(std::lround(x0 + t * (x1 - x0))), y = int(std::lround(y0 + t * (y1 - y0)));
        rect(x - h, y - h, x - h + thick - 1, y - h + thick - 1, c);
    }
}

void Canvas::text(int x, int y, const std::string& s, Rgb c, int scale) {
    const auto& f = font();
    for (std::size_t k = 0; k < s.size(); ++k) {
        char ch = s[k];
        if (ch >= 'a' && ch <= 'z') ch = char(ch - 'a' + 'A');
        auto it = f.find(ch);
        if (it == f.end()) continue;
        for (int r = 0; r < 5; ++r)
            for (int q = 0; q < 3; ++q)
                if (it->second[std::size_t(r)][q] == '#')
                    rect(x + int(k) * 4 * scale + q * scale, y + r * scale, x + int(k) * 4 * scale + q * scale + scale - 1,
                         y + r * scale + scale - 1, c);
    }
}

bool Canvas::write_png(const std::string& path, std::string& err) const {
    const std::string tmp = path + ".tmp";
    FILE* fp = std::fopen(tmp.c_str(), "wb");
    if (!fp) { err = "cannot write " + tmp; return false; }
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png ? png_create_info_struct(png) : nullptr;
    if (!png || !info || setjmp(png_jmpbuf(png))) {
        if (png) png_destroy_write_struct(&png, info ? &info : nullptr);
        std::fclose(fp);
        err = "libpng failed writing " + tmp;
        return false;
    }
    png_init_io(png, fp);
    png_set_IHDR(png, info, png_uint_32(w_), png_uint_32(h_), 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (int y = 0; y < h_; ++y) png_write_row(png, const_cast<png_bytep>(&rgb_[std::size_t(y) * std::size_t(w_) * 3]));
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    std::fclose(fp);
    if (std::rename(tmp.c_str(), path.c_str()) != 0) { err = "cannot rename " + tmp; return false; }
    return true;
}

std::vector<double> ticks(double lo, double hi, int target) {
    std::vector<double> t;
    if (!(hi > lo)) { t.push_back(lo); return t; }
    const double raw = (hi - lo) / std::max(1, target);
    const double mag = std::pow(10.0, std::floor(std::log10(raw)));
    double step = mag;
    for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
        if (m * mag >= raw) { step = m * mag; break; }
    for (double v = std::ceil(lo / step - 1e-9) * step; v <= hi + 1e-9 * step; v += step) t.push_back(std::abs(v) < 1e-12 * step ? 0.0 : v);
    return t;
}

std::string tick_label(double v, double step) {
    char buf[32];
    if (std::abs(v) >= 1e5 || (v != 0 && std::abs(v) < 1e-4)) {
        std::snprintf(buf, sizeof buf, "%.1e", v);
        return buf;
    }
    int dec = 0;  // as many decimals as the step needs
    while (dec < 8) {
        const double s = step * std::pow(10.0, dec);
        if (std::abs(s - std::round(s)) <= 1e-6 * s) break;
        ++dec;
    }
    std::snprintf(buf, sizeof buf, "%.*f", dec, v);
    return buf;
}

Axes::Axes(Canvas& c, int px0, int py0, int px1, int py1, double x0, double x1, double y0, double y1)
    : c_(c), px0_(px0), py0_(py0), px1_(px1), py1_(py1), x0_(x0), x1_(x1), y0_(y0), y1_(y1) {
    if (!(x1_ > x0_)) x1_ = x0_ + 1;
    if (!(y1_ > y0_)) y1_ = y0_ + 1;
}

double Axes::X(double x) const { return px0_ + (x - x0_) / (x1_ - x0_) * (px1_ - px0_); }
double Axes::Y(double y) const { return py1_ - (y - y0_) / (y1_ - y0_) * (py1_ - py0_); }

void Axes::frame(const std::string& xlabel, const std::string& ylabel, const std::string& title) {
    const auto xt = ticks(x0_, x1_), yt = ticks(y0_, y1_);
    const double xs = xt.size() > 1 ? xt[1] - xt[0] : 1, ys = yt.size() > 1 ? yt[1] - yt[0] : 1;
    for (double v : xt) {
        const int x = int(std::lround(X(v)));
        c_.line(x, py0_, x, py1_, kGrey);
        c_.line(x, py1_, x, py1_ + 5, kBlack);
        const std::string s = tick_label(v, xs);
        c_.text(x - Canvas::text_width(s) / 2, py1_ + 9, s, kBlack);
    }
    for (double v : yt) {
        const int y = int(std::lround(Y(v)));
        c_.line(px0_, y, px1_, y, kGrey);
        c_.line(px0_ - 5, y, px0_, y, kBlack);
        const std::string s = tick_label(v, ys);
        c_.text(px0_ - 8 - Canvas::text_width(s), y - 5, s, kBlack);
    }
    c_.line(px0_, py0_, px1_, py0_, kBlack);
    c_.line(px0_, py1_, px1_, py1_, kBlack);
    c_.line(px0_, py0_, px0_, py1_, kBlack);
    c_.line(px1_, py0_, px1_, py1_, kBlack);
    c_.text((px0_ + px1_) / 2 - Canvas::text_width(xlabel) / 2, py1_ + 26, xlabel, kBlack);
    c_.text(px0_ - 8 - Canvas::text_width(ylabel) / 2 - 40, py0_ - 16, ylabel, kBlack);
    c_.text((px0_ + px1_) / 2 - Canvas::text_width(title) / 2, py0_ - 32, title, kBlack);
}

void Axes::polyline(const std::vector<double>& x, const std::vector<double>& y, Rgb c, int thick) {
    for (std::size_t k = 1; k < std::min(x.size(), y.size()); ++k) c_.line(X(x[k - 1]), Y(y[k - 1]), X(x[k]), Y(y[k]), c, thick);
    for (std::size_t k = 0; k < std::min(x.size(), y.size()); ++k) {
        const int px = int(std::lround(X(x[k]))), py = int(std::lround(Y(y[k])));
        c_.rect(px - 2, py - 2, px + 2, py + 2, c);
    }
}

void Axes::bars(const std::vector<double>& lo, const std::vector<double>& hi, const std::vector<double>& h, Rgb c) {
    for (std::size_t k = 0; k < h.size(); ++k)
        c_.rect(int(std::lround(X(lo[k]))) + 1, int(std::lround(Y(h[k]))), int(std::lround(X(hi[k]))) - 1, int(std::lround(Y(y0_))), c);
}

void Axes::errorbars(const std::vector<double>& x, const std::vector<double>& y, const std::vector<double>& e, Rgb c) {
    for (std::size_t k = 0; k < x.size(); ++k) {
        const double px = X(x[k]);
        c_.line(px, Y(y[k] - e[k]), px, Y(y[k] + e[k]), c, 2);
        c_.line(px - 4, Y(y[k] - e[k]), px + 4, Y(y[k] - e[k]), c, 2);
        c_.line(px - 4, Y(y[k] + e[k]), px + 4, Y(y[k] + e[k]), c, 2);
    }
}

void Axes::cell(double x0, double y0, double x1, double y1, Rgb c) {
    c_.rect(int(std::lround(X(x0))), int(std::lround(Y(y1))), int(std::lround(X(x1))) - 1, int(std::lround(Y(y0))) - 1, c);
}

void Axes::arrow(double x, double y, double dx, double dy, Rgb c) {
    const double px = X(x), py = Y(y);
    const double ex = px + dx, ey = py - dy;
    c_.line(px, py, ex, ey, c, 2);
    const double len = std::hypot(dx, dy);
    if (len < 1) return;
    const double ux = dx / len, uy = -dy / len, hl = std::min(6.0, 0.4 * len);
    c_.line(ex, ey, ex - hl * (ux + 0.5 * uy), ey - hl * (uy - 0.5 * ux), c, 2);
    c_.line(ex, ey, ex - hl * (ux - 0.5 * uy), ey - hl * (uy + 0.5 * ux), c, 2);
}

void Axes::legend(const std::vector<std::pair<std::string, Rgb>>& entries) {
    int y = py0_ + 8;
    for (const auto& [name, col] : entries) {
        c_.rect(px1_ - 190, y + 2, px1_ - 174, y + 7, col);
        c_.text(px1_ - 168, y, name, kBlack);
        y += 16;
    }
}

}  // namespace hopperapp::plot
