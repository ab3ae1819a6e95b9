#pragma once

#include <string>

namespace hopperapp {

/// `hopperdem cache list|clear [--dir DIR]`: the settled-bed cache. Returns the exit code.
int cache_command(const std::string& action, const std::string& dir);

}  // namespace hopperapp
