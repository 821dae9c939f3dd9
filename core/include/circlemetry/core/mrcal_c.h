// libmrcal's C headers carry no extern "C" guards; every C++ file that talks to mrcal includes
// this.
#pragma once
extern "C" {
#include <mrcal/mrcal.h>
}
