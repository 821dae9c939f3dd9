cmake_minimum_required(VERSION 3.18)
project(circlemetry VERSION 0.1.0 LANGUAGES CXX)

# Options ---------------------------------------------------------------------------------------
option(CIRCLEMETRY_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(CIRCLEMETRY_BUILD_TESTS "Build the GoogleTest suite" ON)
option(CIRCLEMETRY_BUILD_BENCH "Build the benchmarks under bench/" ON)
option(CIRCLEMETRY_BUILD_PYTHON "Build the Python module (pybind11)" ON)
option(CIRCLEMETRY_FUZZ "Build the libFuzzer targets under fuzz/ (clang; ASan + UBSan)" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})  # developers' several build trees share objects
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)  # the static libraries also go into the Python module
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# Dependencies (all Debian 12 packages; scripts/setup.sh installs them) -----------------------------
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d features2d)
find_package(Ceres 2 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
find_package(PNG REQUIRED)   # core/src/direct_image_readers.cc: gray frames without imgcodecs' registry
find_package(TIFF 4.5 REQUIRED)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
include(DependencyRules)  # no dependency cycles between targets
find_package(Mrcal REQUIRED)  # cmake/FindMrcal.cmake: mrcal ships no pkg-config or CMake config

# Compiler flags ----------------------------------------------------------------------------------
add_library(circlemetry_flags INTERFACE)
target_compile_options(circlemetry_flags INTERFACE -Wall -Wextra -Werror=return-type)
if(CIRCLEMETRY_SANITIZE)
  target_compile_options(circlemetry_flags INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                         -fno-sanitize-recover=undefined)
  target_link_options(circlemetry_flags INTERFACE -fsanitize=address,undefined)
endif()

# One static library per subsystem.
#   circlemetry_add_library(NAME DIR PUBLIC_LINK ... PRIVATE_LINK ...)
# Sources are every .cc under DIR/src; public headers live in DIR/include/circlemetry/<subsystem>/.
function(circlemetry_add_library name dir)
  cmake_parse_arguments(ARG "" "" "PUBLIC_LINK;PRIVATE_LINK" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/${dir}/src/*.cc)
  add_library(${name} STATIC ${srcs})
  add_library(circlemetry::${dir} ALIAS ${name})
  target_include_directories(${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}/${dir}/include> $<INSTALL_INTERFACE:include>)
  target_compile_features(${name} PUBLIC cxx_std_17)
  target_link_libraries(${name} PUBLIC ${ARG_PUBLIC_LINK} PRIVATE circlemetry_flags ${ARG_PRIVATE_LINK})
endfunction()

# core: what calibration and metrology share and neither owns: errors, atomic file writes, robust
# statistics, conics and ellipse fits, the lens-model registry and the camera, camera files (one
# codec per file; mrcal's .cameramodel through libmrcal), grey levels and image loading, limits,
# the thread pool (the only place in circlemetry that starts threads) and timing. metrology builds
# on core alone. Ceres is private (camera.cc's Newton uses ceres::Jet), and so is libmrcal.
circlemetry_add_library(circlemetry_core core
  PUBLIC_LINK Eigen3::Eigen opencv_core Threads::Threads
  PRIVATE_LINK Ceres::ceres opencv_imgcodecs PNG::PNG TIFF::TIFF mrcal::mrcal yaml-cpp
    nlohmann_json::nlohmann_json)
circlemetry_add_library(circlemetry_calib calib
  PUBLIC_LINK circlemetry_core Eigen3::Eigen ${OpenCV_LIBS}
  PRIVATE_LINK Ceres::ceres mrcal::mrcal yaml-cpp nlohmann_json::nlohmann_json)
circlemetry_add_library(circlemetry_metrology metrology
  PUBLIC_LINK circlemetry_core Eigen3::Eigen opencv_core opencv_imgproc
  PRIVATE_LINK Ceres::ceres opencv_calib3d yaml-cpp nlohmann_json::nlohmann_json)
circlemetry_add_library(circlemetry_synth synth
  PUBLIC_LINK circlemetry_calib circlemetry_metrology
  PRIVATE_LINK yaml-cpp nlohmann_json::nlohmann_json)

# The layers: core under everything; calib and metrology side by side, neither reaching the other.
circlemetry_forbid_link(circlemetry_core circlemetry_calib)
circlemetry_forbid_link(circlemetry_core circlemetry_metrology)
circlemetry_forbid_link(circlemetry_metrology circlemetry_calib)
circlemetry_forbid_link(circlemetry_calib circlemetry_metrology)

target_compile_definitions(circlemetry_core PUBLIC CIRCLEMETRY_VERSION="${PROJECT_VERSION}")

# Executables -----------------------------------------------------------------------------------
file(GLOB tool_srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/*.cc)
list(FILTER tool_srcs EXCLUDE REGEX ".*/cli_common\\.cc$")
add_library(circlemetry_cli STATIC ${CMAKE_SOURCE_DIR}/tools/cli_common.cc)
target_include_directories(circlemetry_cli PUBLIC ${CMAKE_SOURCE_DIR}/tools)
target_link_libraries(circlemetry_cli PUBLIC circlemetry_synth PRIVATE circlemetry_flags nlohmann_json::nlohmann_json)
foreach(src ${tool_srcs})
  get_filename_component(exe ${src} NAME_WE)
  add_executable(${exe} ${src})
  target_link_libraries(${exe} PRIVATE circlemetry_cli circlemetry_synth circlemetry_flags
                        nlohmann_json::nlohmann_json yaml-cpp)
endforeach()

if(CIRCLEMETRY_BUILD_BENCH)
  file(GLOB bench_srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/*.cc)
  foreach(src ${bench_srcs})
    get_filename_component(name ${src} NAME_WE)
    add_executable(bench_${name} ${src})
    target_link_libraries(bench_${name} PRIVATE circlemetry_synth circlemetry_flags mrcal::mrcal
                          nlohmann_json::nlohmann_json Threads::Threads)
    target_compile_definitions(bench_${name} PRIVATE CIRCLEMETRY_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  endforeach()
endif()

if(CIRCLEMETRY_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  # One test binary per library, linking that library and what its tests need as fixtures:
  # core's tests link core alone (and libmrcal and OpenCV's projectPoints, their references for the
  # lens models, and libpng/libtiff, which write the layouts cv::imwrite cannot); calib's and
  # metrology's link the renderer (synth) for their synthetic frames; cli's the tools' common code.
  #   tests/cpp/<library>_*_test.cc -> <library>_tests, ctest names "<library>/Suite.Test"
  set(test_libs_core circlemetry_core mrcal::mrcal opencv_calib3d PNG::PNG TIFF::TIFF)
  set(test_libs_calib circlemetry_calib circlemetry_synth mrcal::mrcal)
  set(test_libs_metrology circlemetry_metrology circlemetry_synth)
  set(test_libs_synth circlemetry_synth)
  set(test_libs_cli circlemetry_cli)
  foreach(sub core calib metrology synth cli)
    file(GLOB test_srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/cpp/${sub}_*_test.cc)
    if(test_srcs)
      add_executable(${sub}_tests ${test_srcs} ${CMAKE_SOURCE_DIR}/tests/cpp/test_support.cc)
      target_include_directories(${sub}_tests PRIVATE ${CMAKE_SOURCE_DIR}/tests/cpp)
      target_link_libraries(${sub}_tests PRIVATE ${test_libs_${sub}} circlemetry_flags
                            nlohmann_json::nlohmann_json yaml-cpp GTest::gtest GTest::gtest_main)
      target_compile_definitions(${sub}_tests PRIVATE
        CIRCLEMETRY_SOURCE_DIR="${CMAKE_SOURCE_DIR}" CIRCLEMETRY_BINARY_DIR="${CMAKE_BINARY_DIR}")
      gtest_discover_tests(${sub}_tests TEST_PREFIX "${sub}/" DISCOVERY_TIMEOUT 60)
    endif()
  endforeach()
endif()

if(CIRCLEMETRY_FUZZ)
  add_subdirectory(fuzz)  # docs/fuzzing.md; scripts/fuzz.sh
endif()

# Install: libraries, headers, CLIs and a CMake package (find_package(circlemetry CONFIG) with
# circlemetry::core, ::calib, ::metrology, ::synth). pip's wheel holds the Python module and the
# CLIs (in the environment's scripts directory, on PATH), nothing else.
if(SKBUILD)
  foreach(src ${tool_srcs})
    get_filename_component(exe ${src} NAME_WE)
    install(TARGETS ${exe} RUNTIME DESTINATION ${SKBUILD_SCRIPTS_DIR})
  endforeach()
else()
  include(GNUInstallDirs)
  include(CMakePackageConfigHelpers)
  foreach(lib core calib metrology synth)
    set_target_properties(circlemetry_${lib} PROPERTIES EXPORT_NAME ${lib})
    # mrcal_c.h is how core and calib include libmrcal's C headers from C++; no public header
    # includes it, so a consumer never needs mrcal's headers.
    install(DIRECTORY ${CMAKE_SOURCE_DIR}/${lib}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
            PATTERN mrcal_c.h EXCLUDE)
  endforeach()
  # circlemetry_flags carries only warnings (and sanitizers); static libraries name it as a link
  # dependency, so it is exported too.
  install(TARGETS circlemetry_flags circlemetry_core circlemetry_calib circlemetry_metrology
                  circlemetry_synth
          EXPORT circlemetryTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  foreach(src ${tool_srcs})
    get_filename_component(exe ${src} NAME_WE)
    install(TARGETS ${exe} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  endforeach()
  set(config_dir ${CMAKE_INSTALL_LIBDIR}/cmake/circlemetry)
  install(EXPORT circlemetryTargets NAMESPACE circlemetry:: DESTINATION ${config_dir})
  configure_package_config_file(${CMAKE_SOURCE_DIR}/cmake/circlemetryConfig.cmake.in
                                ${CMAKE_BINARY_DIR}/circlemetryConfig.cmake
                                INSTALL_DESTINATION ${config_dir})
  write_basic_package_version_file(${CMAKE_BINARY_DIR}/circlemetryConfigVersion.cmake
                                   COMPATIBILITY SameMinorVersion)
  install(FILES ${CMAKE_BINARY_DIR}/circlemetryConfig.cmake
                ${CMAKE_BINARY_DIR}/circlemetryConfigVersion.cmake
                ${CMAKE_SOURCE_DIR}/cmake/FindMrcal.cmake
          DESTINATION ${config_dir})
endif()

if(CIRCLEMETRY_BUILD_TESTS)
  # A C++ user's view: install into a fresh prefix, build a small program against it, run it.
  add_test(NAME build/installed_package_is_usable
           COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_SOURCE_DIR}
                   -P ${CMAKE_SOURCE_DIR}/tests/cmake/consumer_test.cmake)
  set_tests_properties(build/installed_package_is_usable PROPERTIES TIMEOUT 600)
  # The no-cycle rule really is on: a project with a cycle under the same rules fails to configure.
  add_test(NAME build/dependency_cycle_is_an_error
           COMMAND ${CMAKE_COMMAND} -S ${CMAKE_SOURCE_DIR}/tests/cmake/dependency_cycle
                   -B ${CMAKE_BINARY_DIR}/dependency_cycle_check -G Ninja)
  set_tests_properties(build/dependency_cycle_is_an_error PROPERTIES
                       PASS_REGULAR_EXPRESSION "dependency graph contains the following strongly connected component")
  # Formatting: every C++ source as clang-format (.clang-format) writes it; skipped without it.
  add_test(NAME build/sources_are_clang_formatted
           COMMAND ${CMAKE_SOURCE_DIR}/scripts/format.sh --check)
  set_tests_properties(build/sources_are_clang_formatted PROPERTIES SKIP_RETURN_CODE 77)
  # And the layering rule: a library reaching a forbidden one through a third fails to configure.
  add_test(NAME build/layering_rule_is_an_error
           COMMAND ${CMAKE_COMMAND} -S ${CMAKE_SOURCE_DIR}/tests/cmake/forbidden_link
                   -B ${CMAKE_BINARY_DIR}/forbidden_link_check -G Ninja)
  set_tests_properties(build/layering_rule_is_an_error PROPERTIES
                       PASS_REGULAR_EXPRESSION "layering rule broken: top must not link low")
endif()

if(CIRCLEMETRY_BUILD_PYTHON AND EXISTS ${CMAKE_SOURCE_DIR}/pybind/CMakeLists.txt)
  add_subdirectory(pybind)
endif()
