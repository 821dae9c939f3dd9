# cmake -DBUILD_DIR=<build> -DSOURCE_DIR=<source> -P consumer_test.cmake
# Installs the build into a fresh prefix, then configures, builds and runs tests/cmake/consumer
# against that prefix only (no access to the source or build tree).
set(prefix "${BUILD_DIR}/install_check/prefix")
set(consumer_build "${BUILD_DIR}/install_check/consumer")
file(REMOVE_RECURSE "${BUILD_DIR}/install_check")
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  message("${out}")
endfunction()
run(${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${prefix}")
foreach(f include/circlemetry/core/parallel.h include/circlemetry/core/camera.h
          include/circlemetry/metrology/gear_measurement.h bin/measure_gear bin/calib_circles
          lib/cmake/circlemetry/circlemetryConfig.cmake)
  if(NOT EXISTS "${prefix}/${f}")
    message(FATAL_ERROR "the install lacks ${f}")
  endif()
endforeach()
run(${CMAKE_COMMAND} -S "${SOURCE_DIR}/tests/cmake/consumer" -B "${consumer_build}" -G Ninja
    -DCMAKE_BUILD_TYPE=Release "-DCMAKE_PREFIX_PATH=${prefix}")
run(${CMAKE_COMMAND} --build "${consumer_build}")
run("${consumer_build}/consumer")
