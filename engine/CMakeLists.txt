# The simulation library: Eigen and the C++ standard library only. No OpenGL, GLFW or ImGui.
set(HOPPER_ENGINE_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/src/walls.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/neighbor.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/simulation.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/thread_pool.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/psd.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/hopper.cpp
  CACHE INTERNAL "")
add_library(engine ${HOPPER_ENGINE_SOURCES})
target_include_directories(engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(engine PUBLIC Eigen3::Eigen Threads::Threads)

# Scene files (TOML) and the parameter records behind them.
find_package(tomlplusplus REQUIRED)
set(HOPPER_SCENE_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/src/params.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/scene.cpp
  CACHE INTERNAL "")
add_library(engine_scene ${HOPPER_SCENE_SOURCES})
target_include_directories(engine_scene PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(engine_scene PUBLIC engine PRIVATE tomlplusplus::tomlplusplus)
