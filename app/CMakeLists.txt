find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

add_executable(hopperdem
  main.cpp
  run_command.cpp
  bench_command.cpp
  study_command.cpp
  analyze_command.cpp
  output.cpp
  plot.cpp
)
find_package(PNG REQUIRED)  # the analysis plots
target_link_libraries(hopperdem PRIVATE engine_scene engine_io CLI11::CLI11 nlohmann_json::nlohmann_json PNG::PNG)

# The render layer (app/render/, shaders/) and `hopperdem render`: OSMesa off-screen GL,
# Dear ImGui for the overlay, libpng for frames (found in the top-level CMakeLists.txt).
if(HOPPER_BUILD_GUI)
  file(GLOB HOPPER_RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/render/*.cpp)
  add_library(render STATIC ${HOPPER_RENDER_SOURCES})
  target_include_directories(render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(render PUBLIC engine_scene CLI11::CLI11 PkgConfig::OSMESA PkgConfig::IMGUI PkgConfig::GLFW PNG::PNG Threads::Threads)
  target_compile_definitions(render PRIVATE HOPPER_SHADER_DIR="${PROJECT_SOURCE_DIR}/shaders")
  target_link_libraries(hopperdem PRIVATE render)
  target_compile_definitions(hopperdem PRIVATE HOPPER_WITH_RENDER)
endif()
