find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

add_executable(hopperdem
  main.cpp
  run_command.cpp
  bench_command.cpp
  peer_export.cpp
  study_command.cpp
  cache_command.cpp
  sweep_study.cpp
  sweep_command.cpp
  analyze_command.cpp
  output.cpp
  figures.cpp
)
find_package(PNG REQUIRED)
find_package(tomlplusplus REQUIRED)  # study files (hopperdem sweep)
target_link_libraries(hopperdem PRIVATE engine_scene engine_io CLI11::CLI11 nlohmann_json::nlohmann_json PNG::PNG tomlplusplus::tomlplusplus)

# The render layer (app/render/, shaders/) and `hopperdem render`: OSMesa off-screen GL,
# Dear ImGui for the overlay, libpng for frames (found in the top-level CMakeLists.txt).
if(HOPPER_BUILD_GUI)
  # Snapshots, colour fields, colormaps and the camera: plain data and math, no GL (the engine
  # thread and its tests use them without a display).
  set(HOPPER_RENDER_DATA_SOURCES
    ${CMAKE_CURRENT_SOURCE_DIR}/render/snapshot.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/render/colormap.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/render/camera.cpp
    CACHE INTERNAL "")
  add_library(render_data STATIC ${HOPPER_RENDER_DATA_SOURCES})
  target_include_directories(render_data PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(render_data PUBLIC engine_scene)

  file(GLOB HOPPER_RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/render/*.cpp)
  list(REMOVE_ITEM HOPPER_RENDER_SOURCES ${HOPPER_RENDER_DATA_SOURCES})
  add_library(render STATIC ${HOPPER_RENDER_SOURCES})
  target_include_directories(render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(render PUBLIC render_data engine_scene engine_io CLI11::CLI11 PkgConfig::OSMESA PkgConfig::IMGUI PkgConfig::GLFW PNG::PNG Threads::Threads)
  target_compile_definitions(render PRIVATE HOPPER_SHADER_DIR="${PROJECT_SOURCE_DIR}/shaders")

  # The GUI's engine thread, command queue, snapshot exchange and scripts: no GL either.
  set(HOPPER_GUI_CORE_SOURCES
    ${CMAKE_CURRENT_SOURCE_DIR}/gui/engine_thread.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/gui/script.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/gui/timeline.cpp
    CACHE INTERNAL "")
  add_library(gui_core STATIC ${HOPPER_GUI_CORE_SOURCES})
  target_include_directories(gui_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(gui_core PUBLIC render_data engine_scene Threads::Threads)

  # `hopperdem gui`: GLFW window, Dear ImGui (with its GLFW backend from libimgui.a), plots.
  add_library(gui STATIC gui/gui_app.cpp gui/controls_panel.cpp gui/plots_panel.cpp gui/status_panel.cpp
              gui/psd_histogram.cpp gui/ladder.cpp gui/recorder.cpp gui/plot.cpp gui/ui_layer.cpp)
  target_link_libraries(gui PUBLIC gui_core render engine_io PkgConfig::GLFW PkgConfig::IMGUI CLI11::CLI11)
  target_compile_definitions(gui PRIVATE HOPPER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

  target_link_libraries(hopperdem PRIVATE gui render)
  target_compile_definitions(hopperdem PRIVATE HOPPER_WITH_RENDER)
endif()
