// Shared by the tests that run `hopperdem` as a subprocess or need a display: run a command
// line with its output captured, and a private Xvfb server for the GLFW window tests.
#pragma once

#include <gtest/gtest.h>

#include <sys/wait.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

namespace hoptest {

/// Runs `hopperdem ARGS` (stdout and stderr into `output`); returns its exit code.
inline int run_hopperdem(const std::string& args, std::string* output = nullptr, const std::string& env = "") {
    const auto log = std::filesystem::temp_directory_path() /
                     ("hopperdem_test_" + std::to_string(::getpid()) + ".log");
    const std::string cmd = env + (env.empty() ? "" : " ") + std::string(HOPPERDEM_BIN) + " " + args + " > " + log.string() + " 2>&1";
    const int rc = std::system(cmd.c_str());
    if (output) {
        std::ifstream in(log);
        std::stringstream ss;
        ss << in.rdbuf();
        *output = ss.str();
    }
    std::filesystem::remove(log);
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : 128 + WTERMSIG(rc);
}

/// Standard output of a shell command.
inline std::string capture(const std::string& cmd) {
    std::string out;
    if (FILE* p = popen(cmd.c_str(), "r")) {
        char buf[256];
        while (std::fgets(buf, sizeof buf, p)) out += buf;
        pclose(p);
    }
    return out;
}

/// A display for the test: the one in DISPLAY, else a private Xvfb on `display` (stopped by
/// the destructor). available() is false when neither exists (the test skips).
class Xvfb {
public:
    explicit Xvfb(int display, const char* screen = "1600x900x24") {
        if (std::getenv("DISPLAY")) {
            ok_ = true;
            return;
        }
        if (std::system("command -v Xvfb > /dev/null") != 0) return;
        const std::string pidfile = "/tmp/hopperdem_xvfb_" + std::to_string(display) + ".pid";
        const std::string cmd = "Xvfb :" + std::to_string(display) + " -screen 0 " + screen +
                                " -nolisten tcp > /dev/null 2>&1 & echo $! > " + pidfile;
        if (std::system(cmd.c_str()) != 0) return;
        std::ifstream(pidfile) >> pid_;
        const std::string name = ":" + std::to_string(display);
        setenv("DISPLAY", name.c_str(), 1);
        // Wait for the server's socket.
        const std::string sock = "/tmp/.X11-unix/X" + std::to_string(display);
        for (int i = 0; i < 50 && !std::filesystem::exists(sock); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
        ok_ = pid_ > 0;
    }
    ~Xvfb() {
        if (pid_ > 0) {
            kill(pid_, SIGTERM);
            unsetenv("DISPLAY");
        }
    }
    Xvfb(const Xvfb&) = delete;
    Xvfb& operator=(const Xvfb&) = delete;
    bool available() const { return ok_; }

private:
    int pid_ = 0;
    bool ok_ = false;
};

}  // namespace hoptest
