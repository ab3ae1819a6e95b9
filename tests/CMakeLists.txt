find_package(GTest REQUIRED)
include(GoogleTest)

# One test program per engine module; all registered with CTest.
function(hopper_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE engine_scene GTest::gtest GTest::gtest_main)
  # The engine's private headers (the SIMD layer, test references): tests only.
  target_include_directories(${name} PRIVATE ${HOPPER_ENGINE_PRIVATE_INCLUDE})
  target_compile_definitions(${name} PRIVATE HOPPER_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             HOPPERDEM_BIN="$<TARGET_FILE:hopperdem>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

hopper_test(test_contact)
hopper_test(test_ledger)
add_dependencies(test_ledger hopperdem)
hopper_test(test_neighbor)
hopper_test(test_periodic)
hopper_test(test_walls)
hopper_test(test_stl)
hopper_test(test_determinism)
hopper_test(test_scene)
hopper_test(test_params)
add_dependencies(test_params hopperdem)
hopper_test(test_cli)
add_dependencies(test_cli hopperdem)
hopper_test(test_psd)
# hopperdem sweep end to end: bad study files, mpirun ranks, a killed sweep resumed.
hopper_test(test_sweep)
find_package(nlohmann_json 3 REQUIRED)
target_link_libraries(test_sweep PRIVATE nlohmann_json::nlohmann_json)
target_link_libraries(test_ledger PRIVATE nlohmann_json::nlohmann_json)
add_dependencies(test_sweep hopperdem)
# Settled beds: --save-bed / --bed to the same bits, the bed cache and its bound, the study's shared beds.
hopper_test(test_beds)
target_link_libraries(test_beds PRIVATE engine_io nlohmann_json::nlohmann_json)
add_dependencies(test_beds hopperdem)
# The fuzzer: mutated scenes, --set values, study files and checkpoints (issue 19).
hopper_test(test_fuzz)
find_package(tomlplusplus REQUIRED)
target_sources(test_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/app/sweep_study.cpp)
target_include_directories(test_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/app)
target_link_libraries(test_fuzz PRIVATE engine_io tomlplusplus::tomlplusplus HDF5::HDF5)  # (the run-file regression cases edit files with the C API)
hopper_test(test_hopper)
hopper_test(test_stability)
# Output and restart: HDF5 run file and checkpoints, VTK read back with VTK's readers, analysis.
hopper_test(test_io)
target_link_libraries(test_io PRIVATE engine_io VTK::IOXML VTK::CommonDataModel VTK::CommonCore)
add_dependencies(test_io hopperdem)

# The full lab scene (minutes): labelled slow; `ctest -LE slow` leaves it out.
add_executable(test_lab test_lab.cpp)
target_link_libraries(test_lab PRIVATE engine_scene GTest::gtest GTest::gtest_main)
target_compile_definitions(test_lab PRIVATE HOPPER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_lab DISCOVERY_TIMEOUT 60 PROPERTIES LABELS slow TIMEOUT 900)

# The render layer: off-screen OSMesa pixels, and `hopperdem render` end to end.
if(HOPPER_BUILD_GUI)
  hopper_test(test_render)
  target_link_libraries(test_render PRIVATE render)
  add_dependencies(test_render hopperdem)
  # The field registry, and the colour menu checked against it.
  hopper_test(test_fields)
  target_link_libraries(test_fields PRIVATE render)
endif()

# The GUI: its engine thread, commands, scripts (no display), and the window under Xvfb.
if(HOPPER_BUILD_GUI)
  hopper_test(test_gui)
  target_link_libraries(test_gui PRIVATE gui_core render)
  add_dependencies(test_gui hopperdem)

  # The snapshot exchange under ThreadSanitizer: the engine, the scene reader and the engine
  # thread compiled again with -fsanitize=thread into this one program (a TSan build of the
  # whole tree is not needed for it). HOPPER_TSAN_TEST=OFF leaves it out.
  option(HOPPER_TSAN_TEST "Build the ThreadSanitizer test of the GUI's snapshot exchange" ON)
  if(HOPPER_TSAN_TEST AND NOT HOPPER_SANITIZE)
    find_package(tomlplusplus REQUIRED)
    add_executable(test_gui_tsan test_gui_tsan.cpp ${HOPPER_ENGINE_SOURCES} ${HOPPER_SCENE_SOURCES}
                   ${HOPPER_RENDER_DATA_SOURCES} ${HOPPER_GUI_CORE_SOURCES})
    target_include_directories(test_gui_tsan PRIVATE ${PROJECT_SOURCE_DIR}/engine/include ${HOPPER_ENGINE_PRIVATE_INCLUDE} ${PROJECT_SOURCE_DIR}/app)
    target_link_libraries(test_gui_tsan PRIVATE Eigen3::Eigen tomlplusplus::tomlplusplus Threads::Threads GTest::gtest GTest::gtest_main)
    target_compile_options(test_gui_tsan PRIVATE -fsanitize=thread -O1 -g)
    target_link_options(test_gui_tsan PRIVATE -fsanitize=thread)
    target_compile_definitions(test_gui_tsan PRIVATE HOPPER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    # TSan reports make the program exit non-zero (halt_on_error: stop at the first race).
    gtest_discover_tests(test_gui_tsan DISCOVERY_TIMEOUT 60
                         PROPERTIES ENVIRONMENT "TSAN_OPTIONS=halt_on_error=1 exitcode=66 second_deadlock_stack=1")
  endif()
endif()

# The scalar lane: the engine's tests again with the SIMD layer capped at the x86-64 baseline
# (HOPPER_SIMD=baseline: the scalar twins of every AVX-512 stage, the baseline contact
# kernel), so that both paths are tested whatever CPU runs the suite (about 10 s).
foreach(prog test_contact test_neighbor test_determinism test_periodic test_walls)
  add_test(NAME ScalarLane.${prog} COMMAND ${prog})
  set_tests_properties(ScalarLane.${prog} PROPERTIES ENVIRONMENT "HOPPER_SIMD=baseline" LABELS scalar)
endforeach()
