find_package(GTest REQUIRED)
include(GoogleTest)

# One test program per engine module; all registered with CTest.
function(hopper_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE engine_scene GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE HOPPER_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             HOPPERDEM_BIN="$<TARGET_FILE:hopperdem>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

hopper_test(test_contact)
hopper_test(test_neighbor)
hopper_test(test_periodic)
hopper_test(test_walls)
hopper_test(test_determinism)
hopper_test(test_scene)
hopper_test(test_cli)
add_dependencies(test_cli hopperdem)
hopper_test(test_psd)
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
