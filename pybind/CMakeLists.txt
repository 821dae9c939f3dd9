# The Python module circlemetry: one extension circlemetry._core (pybind11, one binding file per C++
# header area) plus the pure-Python package in pybind/circlemetry/, assembled into
# ${CMAKE_BINARY_DIR}/python/circlemetry/ so that PYTHONPATH=build/python imports it without install.
# `pip install .` (scikit-build-core, pyproject.toml) builds the same target and installs both.
find_package(Python 3.8 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.10 CONFIG REQUIRED)

set(CIRCLEMETRY_PYTHON_DIR ${CMAKE_BINARY_DIR}/python/circlemetry)

# Binding sources are listed, not globbed: a file is added once the library code it binds links.
pybind11_add_module(_core MODULE
  main.cc
  helpers.cc
  camera.cc
  camera_io.cc
  camera_exports.cc
  board.cc
  conic.cc
  ellipse_fit.cc
  circle_image.cc
  observations.cc
  calibrate.cc
  circle_pose.cc
  gear_spec.cc
  gear_measurement.cc
  presets.cc
  synth.cc
  parallel.cc
  image_io.cc
)
target_include_directories(_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(_core PRIVATE circlemetry_synth circlemetry_flags)
set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CIRCLEMETRY_PYTHON_DIR})

# The pure-Python part is copied at build time, so editing a .py needs only a rebuild.
file(GLOB py_package_files CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/circlemetry/*.py
  ${CMAKE_CURRENT_SOURCE_DIR}/circlemetry/*.pyi
  ${CMAKE_CURRENT_SOURCE_DIR}/circlemetry/py.typed)
set(py_package_outputs)
foreach(src ${py_package_files})
  get_filename_component(name ${src} NAME)
  add_custom_command(OUTPUT ${CIRCLEMETRY_PYTHON_DIR}/${name}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${src} ${CIRCLEMETRY_PYTHON_DIR}/${name}
    DEPENDS ${src} COMMENT "Copying circlemetry/${name}" VERBATIM)
  list(APPEND py_package_outputs ${CIRCLEMETRY_PYTHON_DIR}/${name})
endforeach()
add_custom_target(circlemetry_python_files ALL DEPENDS ${py_package_outputs})
add_dependencies(_core circlemetry_python_files)

if(SKBUILD)  # pip install .: the wheel holds the package directory circlemetry/
  install(TARGETS _core LIBRARY DESTINATION circlemetry)
  install(FILES ${py_package_files} DESTINATION circlemetry)
endif()
