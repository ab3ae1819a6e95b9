// A small raster plotting helper for the analysis figures, with no display and no GL: a
// canvas with axes and ticks, lines, bars, error bars, a heat map with arrows, a built-in
// 3x5 bitmap font (digits, capitals, a few signs), written as PNG through libpng.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace hopperapp::plot {

using Rgb = std::array<unsigned char, 3>;

inline constexpr Rgb kBlack{0, 0, 0}, kWhite{255, 255, 255}, kGrey{200, 200, 200};
inline constexpr Rgb kBlue{31, 119, 180}, kOrange{255, 127, 14}, kGreen{44, 160, 44}, kRed{214, 39, 40};

/// Viridis-like colour of t in [0, 1].
Rgb colormap(double t);

class Canvas {
public:
    Canvas(int w, int h);
    int width() const { return w_; }
    int height() const { return h_; }
    void pixel(int x, int y, Rgb c);
    void rect(int x0, int y0, int x1, int y1, Rgb c);  ///< filled, inclusive
    void line(double x0, double y0, double x1, double y1, Rgb c, int thick = 1);
    /// Text of the built-in font (lower case is drawn as capitals), scale s pixels per dot.
    void text(int x, int y, const std::string& s, Rgb c, int scale = 2);
    static int text_width(const std::string& s, int scale = 2) { return int(s.size()) * 4 * scale; }
    bool write_png(const std::string& path, std::string& err) const;

private:
    int w_, h_;
    std::vector<unsigned char> rgb_;
};

/// A plot area inside a canvas: data ranges mapped to a pixel box, with axes, ticks and labels.
class Axes {
public:
    Axes(Canvas& c, int px0, int py0, int px1, int py1, double x0, double x1, double y0, double y1);
    double X(double x) const;   ///< data to pixel
    double Y(double y) const;
    void frame(const std::string& xlabel, const std::string& ylabel, const std::string& title);
    void polyline(const std::vector<double>& x, const std::vector<double>& y, Rgb c, int thick = 2);
    void bars(const std::vector<double>& lo, const std::vector<double>& hi, const std::vector<double>& h, Rgb c);
    void errorbars(const std::vector<double>& x, const std::vector<double>& y, const std::vector<double>& e, Rgb c);
    void cell(double x0, double y0, double x1, double y1, Rgb c);
    void arrow(double x, double y, double dx_px, double dy_px, Rgb c);
    void legend(const std::vector<std::pair<std::string, Rgb>>& entries);
    Canvas& canvas() { return c_; }

private:
    Canvas& c_;
    int px0_, py0_, px1_, py1_;
    double x0_, x1_, y0_, y1_;
};

/// "Nice" tick values covering [lo, hi].
std::vector<double> ticks(double lo, double hi, int target = 5);
std::string tick_label(double v, double step);

}  // namespace hopperapp::plot
