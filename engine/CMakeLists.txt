# The simulation library: Eigen and the C++ standard library only. No OpenGL, GLFW or ImGui.
add_library(engine
  src/walls.cpp
  src/neighbor.cpp
  src/simulation.cpp
  src/thread_pool.cpp
  src/psd.cpp
  src/hopper.cpp
)
target_include_directories(engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(engine PUBLIC Eigen3::Eigen Threads::Threads)

# Scene files (TOML) and the parameter records behind them.
find_package(tomlplusplus REQUIRED)
add_library(engine_scene
  src/params.cpp
  src/scene.cpp
)
target_include_directories(engine_scene PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(engine_scene PUBLIC engine PRIVATE tomlplusplus::tomlplusplus)
