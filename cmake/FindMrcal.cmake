# Finds Debian's libmrcal-dev (mrcal 2.2), which ships neither a pkg-config file nor a CMake config.
# Defines the imported target mrcal::mrcal. Its headers lack extern "C" guards: include them through
# <circlemetry/core/mrcal_c.h> (calib/src) rather than directly.
find_path(MRCAL_INCLUDE_DIR mrcal/mrcal.h)
find_library(MRCAL_LIBRARY NAMES mrcal)
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(Mrcal
  REQUIRED_VARS MRCAL_LIBRARY MRCAL_INCLUDE_DIR
  REASON_FAILURE_MESSAGE "install it with: apt-get install libmrcal-dev (scripts/setup.sh does)")
if(Mrcal_FOUND AND NOT TARGET mrcal::mrcal)
  add_library(mrcal::mrcal UNKNOWN IMPORTED)
  # SYSTEM include keeps -Wpedantic quiet about mrcal's anonymous structs.
  set_target_properties(mrcal::mrcal PROPERTIES
    IMPORTED_LOCATION "${MRCAL_LIBRARY}"
    INTERFACE_SYSTEM_INCLUDE_DIRECTORIES "${MRCAL_INCLUDE_DIR}")
endif()
mark_as_advanced(MRCAL_INCLUDE_DIR MRCAL_LIBRARY)
