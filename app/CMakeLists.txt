find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

add_executable(hopperdem
  main.cpp
  run_command.cpp
)
target_link_libraries(hopperdem PRIVATE engine_scene CLI11::CLI11 nlohmann_json::nlohmann_json)
