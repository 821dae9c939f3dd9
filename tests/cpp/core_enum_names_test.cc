// core/enum_names.h: one table per enum gives its names, the parser and the choices, in the
// table's order, and the parser's error lists every name.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "circlemetry/core/ellipse_fit.h"
#include "circlemetry/core/enum_names.h"
#include "circlemetry/core/errors.h"

namespace circlemetry {

enum class TestFruit { kApple, kPear, kQuince };

template <>
struct EnumNameTable<TestFruit> {
  static constexpr std::string_view kWhat = "fruit";
  static constexpr std::array<std::pair<TestFruit, std::string_view>, 3> kNames = {{
      {TestFruit::kPear, "pear"},  // the table's order, not the enum's, is the listing order
      {TestFruit::kApple, "apple"},
      {TestFruit::kQuince, "quince"},
  }};
};

namespace {

TEST(EnumNames, NamesParseBackAndListInTableOrder) {
  EXPECT_EQ(EnumNames<TestFruit>(), (std::vector<std::string>{"pear", "apple", "quince"}));
  for (TestFruit f : {TestFruit::kApple, TestFruit::kPear, TestFruit::kQuince})
    EXPECT_EQ(EnumFromName<TestFruit>(EnumName(f)), f);
  EXPECT_EQ(EnumName(static_cast<TestFruit>(7)), "?");
}

TEST(EnumNames, AnUnknownNameIsAnInputErrorListingEveryName) {
  try {
    EnumFromName<TestFruit>("plum");
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "fruit 'plum': expected pear, apple or quince");
  }
}

// A real table: the ellipse fitters' names as the files and CLIs spell them.
TEST(EnumNames, EllipseFitMethodsRoundTripThroughTheirTable) {
  const std::vector<std::string> names = EnumNames<EllipseFitMethod>();
  ASSERT_EQ(names.size(), 5u);
  for (const std::string& n : names) EXPECT_EQ(ToString(EllipseFitMethodFromString(n)), n);
  EXPECT_EQ(ToString(EllipseFitMethod::kHyperLS), "hyper");
  EXPECT_THROW(EllipseFitMethodFromString("Hyper"), InputError);  // names are case-sensitive
}

}  // namespace
}  // namespace circlemetry
