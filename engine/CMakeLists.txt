# The simulation library: Eigen and the C++ standard library only. No OpenGL, GLFW or ImGui.
add_library(engine
  src/walls.cpp
  src/neighbor.cpp
  src/simulation.cpp
  src/thread_pool.cpp
  src/psd.cpp
  src/hopper.cpp
  src/fields.cpp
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

# Output: the HDF5 run file, XDMF, checkpoints (HDF5 C API) and VTK XML files for ParaView.
# Apart from `engine`, which stays Eigen-only; linked by the command line and the tests.
# (HDF5 and VTK are found in the top-level CMakeLists.txt: the tests use VTK's readers too.)
add_library(engine_io
  src/io/frame.cpp
  src/io/h5.cpp
  src/io/vtk.cpp
  src/io/analysis.cpp
)
target_include_directories(engine_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(engine_io PUBLIC engine PRIVATE HDF5::HDF5 VTK::CommonCore VTK::CommonDataModel VTK::IOXML)
