# The simulation library: Eigen and the C++ standard library only. No OpenGL, GLFW or ImGui.
set(HOPPER_ENGINE_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/src/walls.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/neighbor.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/particles.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/sim/simulation.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/sim/step.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/sim/pair_stage.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/sim/wall_stage.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/sim/lists.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/sim/guards.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/sim/checkpoint.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/sim/ledger.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/simd/cpu.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/simd/kernel.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/simd/stages.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/simd/pack.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/simd/integrate.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/simd/run_scan.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/thread_pool.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/psd.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/hopper.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/correlations.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/hopper_fill.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/run.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/fields.cpp
  CACHE INTERNAL "")
# The private headers (engine/src: the SIMD layer, the simulation's workspace, test references)
# are seen by the engine and its tests, never by the app.
set(HOPPER_ENGINE_PRIVATE_INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/src CACHE INTERNAL "")
add_library(engine ${HOPPER_ENGINE_SOURCES})
target_include_directories(engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(engine PUBLIC Eigen3::Eigen Threads::Threads)
# Same bits on every path: the scalar twins and the AVX-512 stages (src/simd/stages.h) must
# round alike, and so must every other translation unit whatever -march it is built for
# (HOPPER_NATIVE): no contraction of a multiply and an add into one fused operation anywhere
# in the engine ...
target_compile_options(engine PRIVATE -ffp-contract=off)
# ... but in the contact kernel, which both paths call (src/simd/kernel.cpp): its AVX2 and
# AVX-512 builds may fuse. It becomes SIMD code only when sqrt need not set errno and a
# division or square root may be evaluated on lanes whose result a select then discards
# (neither changes a single result: nothing reads errno or the floating-point exception
# flags). Check with -fopt-info-vec: every variant's lane loop is vectorised for baseline
# x86-64, AVX2 and AVX-512.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/simd/kernel.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=fast;-fno-math-errno;-fno-trapping-math")

# Scene files (TOML) and the parameter records behind them.
find_package(tomlplusplus REQUIRED)
set(HOPPER_SCENE_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/src/params.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/params_text.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/scene.cpp
  CACHE INTERNAL "")
add_library(engine_scene ${HOPPER_SCENE_SOURCES})
target_include_directories(engine_scene PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(engine_scene PUBLIC engine PRIVATE tomlplusplus::tomlplusplus)

# Output: the HDF5 run file, XDMF, checkpoints (HDF5 C API) and VTK XML files for ParaView.
# Apart from `engine`, which stays Eigen-only; linked by the command line and the tests.
# (HDF5 and VTK are found in the top-level CMakeLists.txt: the tests use VTK's readers too.)
add_library(engine_io
  src/io/frame.cpp
  src/io/checkpoint_file.cpp
  src/io/h5_common.cpp
  src/io/run_file.cpp
  src/io/vtk.cpp
  src/io/analysis.cpp
  src/io/beds.cpp
)
target_include_directories(engine_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(engine_io PUBLIC engine PRIVATE HDF5::HDF5 VTK::CommonCore VTK::CommonDataModel VTK::IOXML)
