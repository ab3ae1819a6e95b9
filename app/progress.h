// Progress on a terminal (a bar with an ETA, redrawn in place) or plain lines otherwise.
#pragma once

#include <chrono>
#include <cstdio>
#include <string>
#include <unistd.h>

namespace hopperapp {

class Progress {
public:
    explicit Progress(bool quiet) : quiet_(quiet), tty_(isatty(fileno(stderr))) {}

    /// fraction in [0,1]; `what` a short status text.
    void update(double fraction, const std::string& what) {
        if (quiet_) return;
        const auto now = Clock::now();
        const double el = std::chrono::duration<double>(now - start_).count();
        const double since = std::chrono::duration<double>(now - last_).count();
        if (tty_ ? since < 0.2 : since < 10.0) return;
        last_ = now;
        const double eta = fraction > 1e-9 ? el * (1 - fraction) / fraction : 0;
        if (tty_) {
            const int width = 30;
            const int fill = int(fraction * width + 0.5);
            std::fprintf(stderr, "\r[%.*s%*s] %5.1f%%  %s  elapsed %s  ETA %s   ", fill,
                         "##############################", width - fill, "", 100 * fraction, what.c_str(),
                         hms(el).c_str(), hms(eta).c_str());
        } else {
            std::fprintf(stderr, "progress %5.1f%%  %s  elapsed %s  ETA %s\n", 100 * fraction, what.c_str(),
                         hms(el).c_str(), hms(eta).c_str());
        }
        std::fflush(stderr);
    }
    void done() {
        if (!quiet_ && tty_) std::fprintf(stderr, "\n");
    }

private:
    using Clock = std::chrono::steady_clock;
    static std::string hms(double s) {
        char b[32];
        const int t = int(s + 0.5);
        std::snprintf(b, sizeof b, "%d:%02d:%02d", t / 3600, (t / 60) % 60, t % 60);
        return b;
    }
    bool quiet_, tty_;
    Clock::time_point start_ = Clock::now();
    Clock::time_point last_ = Clock::now() - std::chrono::hours(1);
};

}  // namespace hopperapp
