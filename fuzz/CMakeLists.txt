# libFuzzer targets (docs/fuzzing.md), built with -DCIRCLEMETRY_FUZZ=ON and clang into their own
# build tree; scripts/fuzz.sh configures, builds and runs them.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "CIRCLEMETRY_FUZZ needs clang (libFuzzer): configure with CXX=clang++, as "
                      "scripts/fuzz.sh does")
endif()
if(CIRCLEMETRY_SANITIZE)
  message(FATAL_ERROR "CIRCLEMETRY_FUZZ brings its own sanitizers; leave CIRCLEMETRY_SANITIZE off")
endif()

# Every library of this build gets coverage instrumentation for the fuzzer and ASan + UBSan; UB
# aborts instead of printing and going on, so that the fuzzer counts it as a crash.
target_compile_options(circlemetry_flags INTERFACE -fsanitize=fuzzer-no-link,address,undefined
                       -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
target_link_options(circlemetry_flags INTERFACE -fsanitize=address,undefined)

add_library(circlemetry_fuzz_util STATIC fuzz_util.cc)
target_include_directories(circlemetry_fuzz_util PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(circlemetry_fuzz_util PUBLIC circlemetry_calib circlemetry_metrology
                      PRIVATE circlemetry_flags)

# One executable per fuzz/<name>_fuzzer.cc, with its seed corpus in fuzz/corpus/<name>/ and its
# dictionary (if any) in fuzz/dict/<name>.dict.
file(GLOB fuzzer_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzzer.cc)
set(fuzzers)
foreach(src ${fuzzer_srcs})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE circlemetry_fuzz_util circlemetry_flags)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  list(APPEND fuzzers ${name})
endforeach()
add_custom_target(fuzzers DEPENDS ${fuzzers})
